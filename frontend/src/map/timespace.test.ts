import {describe, expect, it} from 'vitest';
import type {TrackRow} from './rows';
import {timeSpace, timeTicks} from './timespace';

function row(
  id: string,
  scanlineId: string,
  s: number[] | null,
  measured: boolean[] | null,
): TrackRow {
  const times = (s ?? [0, 0]).map((_, i) => i);
  return {
    id,
    scanlineId,
    movement: null,
    path: times.map((t) => [t, 0]),
    times,
    speeds: times.map(() => 30),
    measured,
    s,
    measuredFrac: null,
    meanSpeed: 30,
    travelTime: null,
    tStart: 0,
    tEnd: times.length - 1,
    nPoints: times.length,
  };
}

describe('time-space diagram', () => {
  it('draws the scanline tracks with their distance along it, entry at the top', () => {
    const rows = [
      row('a', 'NB', [0, 10, 20, 30, 40], null),
      row('b', 'SB', [0, 5], null),
      row('c', 'NB', null, null), // no distances: not drawn
    ];
    const ts = timeSpace(rows, 'NB', {width: 400, height: 100, t0: 0, t1: 4, domain: [0, 60]});
    expect(ts.tracks).toBe(1);
    expect(ts.sMax).toBe(40);
    expect(ts.paths).toHaveLength(1);
    expect(ts.paths[0]?.d).toBe('M0.0 0.0L100.0 25.0L200.0 50.0L300.0 75.0L400.0 100.0');
    expect(ts.paths[0]?.inferred).toBe(false);
    expect(ts.sTicks[0]).toBe(0);
    expect(ts.sTicks[ts.sTicks.length - 1]).toBe(40);
  });

  it('splits a track into measured and inferred runs that share their boundary vertex', () => {
    // an extrapolated head (0, 1), measured middle, a bridged vertex (4)
    const r = row(
      'a',
      'NB',
      [0, 10, 20, 30, 40, 50, 60],
      [false, false, true, true, false, true, true],
    );
    const ts = timeSpace([r], 'NB', {width: 600, height: 60, t0: 0, t1: 6, domain: [0, 60]});
    expect(ts.paths.map((p) => p.inferred)).toEqual([true, false, true, false]);
    const ends = ts.paths.map((p) => p.d.split('L').length);
    // head: vertices 0-2; measured 2-3; bridged 3-5; measured 5-6
    expect(ends).toEqual([3, 2, 3, 2]);
    expect(ts.paths[1]?.d.startsWith('M200.0 20.0')).toBe(true);
  });

  it('puts round time ticks inside the span', () => {
    expect(timeTicks(0, 40)).toEqual([0, 10, 20, 30, 40]);
    expect(timeTicks(3.2, 9.9)).toEqual([4, 6, 8]);
    expect(timeTicks(0, 3600).length).toBeLessThanOrEqual(8);
  });
});
