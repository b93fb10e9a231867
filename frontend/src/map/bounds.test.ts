import {WebMercatorViewport} from '@deck.gl/core';
import {describe, expect, it} from 'vitest';
import {GEO_TRACKS, PIXEL_TRACKS} from '../__fixtures__/tracks';
import {
  type Bounds,
  boundsOf,
  boundsSizeMeters,
  fitGeo,
  fitOrtho,
  metersPerPixel,
  niceFloor,
  rowsBounds,
  scaleBar,
} from './bounds';
import {boundsRing, gridStep, makeGrid} from './grid';
import {collectionToTrackSet} from './rows';

describe('bounds', () => {
  it('computes the extent of rows', () => {
    expect(rowsBounds(collectionToTrackSet(PIXEL_TRACKS).rows)).toEqual([100, 50, 400, 300]);
    expect(boundsOf([])).toBeNull();
    const b = rowsBounds(collectionToTrackSet(GEO_TRACKS).rows) as Bounds;
    const [w, h] = boundsSizeMeters(b);
    expect(w).toBeCloseTo(10, 0);
    expect(h).toBeCloseTo(10, 0);
  });

  it('fits a Web-Mercator view around geo bounds', () => {
    const b: Bounds = [-74.447, 40.4955, -74.445, 40.497];
    const width = 1000;
    const height = 700;
    const view = fitGeo(b, {width, height, padding: 50});
    const vp = new WebMercatorViewport({width, height, ...view});
    const corners = [vp.project([b[0], b[1]]), vp.project([b[2], b[3]])];
    for (const [x, y] of corners) {
      expect(x).toBeGreaterThanOrEqual(49);
      expect(x).toBeLessThanOrEqual(width - 49);
      expect(y).toBeGreaterThanOrEqual(49);
      expect(y).toBeLessThanOrEqual(height - 49);
    }
    // tight along the limiting axis: the data fills the padded height
    const spanY = Math.abs((corners[0]?.[1] ?? 0) - (corners[1]?.[1] ?? 0));
    const spanX = Math.abs((corners[0]?.[0] ?? 0) - (corners[1]?.[0] ?? 0));
    expect(Math.max(spanX / (width - 100), spanY / (height - 100))).toBeCloseTo(1, 2);
    expect(view.longitude).toBeCloseTo(-74.446, 6);
  });

  it('does not zoom to infinity on a single point', () => {
    const view = fitGeo([-74.4461, 40.4963, -74.4461, 40.4963], {width: 800, height: 600});
    expect(Number.isFinite(view.zoom)).toBe(true);
    expect(view.zoom).toBeLessThanOrEqual(22);
    const ortho = fitOrtho([5, 5, 5, 5], {width: 800, height: 600});
    expect(Number.isFinite(ortho.zoom)).toBe(true);
  });

  it('fits an orthographic (pixel) view', () => {
    const view = fitOrtho([0, 0, 1920, 1080], {width: 1000, height: 600, padding: 20});
    expect(view.target).toEqual([960, 540, 0]);
    // min(960/1920, 560/1080) = 0.5 → zoom −1
    expect(view.zoom).toBeCloseTo(-1);
    expect(view.minZoom).toBeLessThan(view.zoom);
    expect(view.maxZoom).toBeGreaterThan(view.zoom);
  });

  it('gives metres per pixel and a nice scale bar', () => {
    // deck.gl zoom 0 is one 512-px world: the equator is 40075 km wide
    expect(metersPerPixel(0, 0)).toBeCloseTo(40075016.686 / 512, 3);
    expect(metersPerPixel(60, 1)).toBeCloseTo(40075016.686 / 512 / 4, 3);
    expect(niceFloor(73)).toBe(50);
    expect(niceFloor(0.3)).toBeCloseTo(0.2);
    const bar = scaleBar(0.5, 'm', 120);
    expect(bar).toEqual({px: 100, label: '50 m', value: 50});
    expect(scaleBar(20, 'm', 120).label).toBe('2 km');
    expect(scaleBar(1, 'px', 120).label).toBe('100 px');
  });
});

describe('grid', () => {
  it('chooses nice cell sizes', () => {
    expect(gridStep(100)).toBe(10);
    expect(gridStep(180)).toBe(10);
    expect(gridStep(250)).toBe(20);
  });

  it('covers the data with a metric grid in geo mode', () => {
    const b: Bounds = [-74.447, 40.4955, -74.445, 40.497];
    const grid = makeGrid(b, 'geo');
    expect(grid.unit).toBe('m');
    const [w, h] = boundsSizeMeters(b);
    expect(grid.step).toBe(gridStep(Math.max(w, h)));
    const xs = grid.lines.flatMap((l) => [l.source[0], l.target[0]]);
    const ys = grid.lines.flatMap((l) => [l.source[1], l.target[1]]);
    expect(Math.min(...xs)).toBeLessThan(b[0]);
    expect(Math.max(...xs)).toBeGreaterThan(b[2]);
    expect(Math.min(...ys)).toBeLessThan(b[1]);
    expect(Math.max(...ys)).toBeGreaterThan(b[3]);
    expect(grid.lines.some((l) => l.major)).toBe(true);
    expect(grid.lines.some((l) => !l.major)).toBe(true);
  });

  it('uses image pixels in pixel mode', () => {
    const grid = makeGrid([0, 0, 1000, 500], 'pixel');
    expect(grid.unit).toBe('px');
    expect(grid.step).toBe(100);
    // vertical lines at multiples of the step from the centre
    const verticals = grid.lines.filter((l) => l.source[0] === l.target[0]).map((l) => l.source[0]);
    expect(verticals).toContain(500);
    expect(verticals).toContain(600);
  });

  it('outlines a bounds rectangle as a closed ring', () => {
    const ring = boundsRing([0, 0, 2, 1]);
    expect(ring).toHaveLength(5);
    expect(ring[0]).toEqual(ring[4]);
  });
});
