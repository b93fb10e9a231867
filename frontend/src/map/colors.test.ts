import {describe, expect, it} from 'vitest';
import {
  isRound,
  legendTicks,
  NO_SPEED_COLOR,
  niceMax,
  quantile,
  rampColor,
  rampGradientCss,
  SPEED_RAMP,
  speedColor,
  speedDomain,
} from './colors';
import rampJson from './speed-ramp.json';

describe('speed ramp', () => {
  it('is the shared JSON ramp used by the e2e pixel check', () => {
    expect(SPEED_RAMP).toEqual(rampJson.stops);
    expect(SPEED_RAMP.length).toBeGreaterThanOrEqual(3);
  });

  it('interpolates between stops and clamps outside [0, 1]', () => {
    expect(rampColor(0)).toEqual(SPEED_RAMP[0]);
    expect(rampColor(1)).toEqual(SPEED_RAMP[SPEED_RAMP.length - 1]);
    expect(rampColor(-3)).toEqual(SPEED_RAMP[0]);
    expect(rampColor(7)).toEqual(SPEED_RAMP[SPEED_RAMP.length - 1]);
    expect(rampColor(Number.NaN)).toEqual(SPEED_RAMP[0]);
    const ramp = [
      [0, 0, 0],
      [100, 200, 50],
    ] as const;
    expect(rampColor(0.5, ramp as never)).toEqual([50, 100, 25]);
  });

  it('maps speeds through the domain, unknown speeds to the neutral colour', () => {
    expect(speedColor(0, [0, 60])).toEqual([...SPEED_RAMP[0]!, 255]);
    expect(speedColor(60, [0, 60], 128)).toEqual([...SPEED_RAMP[SPEED_RAMP.length - 1]!, 128]);
    expect(speedColor(200, [0, 60])).toEqual([...SPEED_RAMP[SPEED_RAMP.length - 1]!, 255]);
    expect(speedColor(null, [0, 60])).toEqual([...NO_SPEED_COLOR, 255]);
    expect(speedColor(Number.NaN, [0, 60])).toEqual([...NO_SPEED_COLOR, 255]);
    // a degenerate domain does not divide by zero
    expect(speedColor(5, [10, 10])).toEqual([...SPEED_RAMP[0]!, 255]);
  });

  it('builds a CSS gradient through every stop', () => {
    const css = rampGradientCss();
    expect(css.startsWith('linear-gradient(90deg')).toBe(true);
    expect(css.match(/rgb\(/g)?.length).toBe(SPEED_RAMP.length);
  });
});

describe('domain and ticks', () => {
  it('picks round legend maxima', () => {
    expect(niceMax(61)).toBe(80);
    expect(niceMax(20)).toBe(20);
    expect(niceMax(21)).toBe(25);
    expect(niceMax(47)).toBe(50);
    expect(niceMax(101)).toBe(120);
    expect(niceMax(0)).toBe(1);
    expect(isRound(15)).toBe(true);
    expect(isRound(17.5)).toBe(false);
  });

  it('uses the 98th percentile with a floor', () => {
    const speeds = Array.from({length: 100}, (_, i) => i); // 0..99
    expect(quantile(speeds, 0.5)).toBeCloseTo(49.5);
    expect(speedDomain(speeds)).toEqual([0, 100]);
    expect(speedDomain([1, 2, 3])).toEqual([0, 20]);
    expect(speedDomain([null, undefined, Number.NaN])).toEqual([0, 20]);
    expect(speedDomain([30, 40, null], 5)).toEqual([0, 40]);
  });

  it('places ticks on round steps from 0 to the maximum', () => {
    expect(legendTicks([0, 80])).toEqual([0, 20, 40, 60, 80]);
    expect(legendTicks([0, 60])).toEqual([0, 15, 30, 45, 60]);
    expect(legendTicks([0, 100])).toEqual([0, 25, 50, 75, 100]);
    expect(legendTicks([5, 5])).toEqual([5]);
  });
});
