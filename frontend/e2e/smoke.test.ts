import {describe, expect, it} from 'vitest';
// @ts-expect-error: plain-JS Node script without type declarations
import {countRampPixels, rampSamples} from './smoke.mjs';

function image(width: number, height: number, fill: [number, number, number]) {
  const data = new Uint8Array(width * height * 4);
  for (let i = 0; i < width * height; i++) data.set([...fill, 255], i * 4);
  return {width, height, data};
}

describe('smoke pixel check', () => {
  it('samples the ramp end to end', () => {
    const s = rampSamples();
    expect(s).toHaveLength(64);
    expect(s[0]).toEqual([229, 57, 53]);
  });

  it('counts ramp-coloured pixels inside the map box, outside overlays', () => {
    const png = image(100, 50, [12, 18, 26]);
    // a 40×10 stripe in the slowest ramp colour, half of it under an overlay
    for (let y = 20; y < 30; y++) {
      for (let x = 10; x < 50; x++) png.data.set([229, 57, 53], (y * 100 + x) * 4);
    }
    const box = {x: 0, y: 0, width: 100, height: 50};
    expect(countRampPixels(png, box, []).count).toBe(400);
    expect(countRampPixels(png, box, [{x: 30, y: 0, width: 70, height: 50}]).count).toBe(200);
    expect(countRampPixels(png, box, []).area).toBe(5000);
  });

  it('ignores grey grid lines and the background', () => {
    const png = image(20, 20, [120, 140, 165]);
    expect(countRampPixels(png, {x: 0, y: 0, width: 20, height: 20}, []).count).toBe(0);
  });
});
