/**
 * A subtle reference grid instead of basemap tiles: square cells of a nice size (metres on the
 * ground in geo mode, image pixels in pixel mode) covering the data extent with a margin.
 */
import {type Bounds, boundsCenter, metersPerDegree, niceFloor} from './bounds';
import type {CoordMode, Position2} from './rows';

export interface GridLine {
  source: Position2;
  target: Position2;
  /** every fifth line is drawn a little stronger */
  major: boolean;
}

export interface Grid {
  lines: GridLine[];
  /** cell size in metres (geo) or pixels (pixel) */
  step: number;
  unit: 'm' | 'px';
}

/** Cell size giving about `cells` cells across the larger side of an extent. */
export function gridStep(extent: number, cells = 10): number {
  return niceFloor(Math.max(extent, 1e-6) / cells);
}

/** Grid lines in data coordinates (lon/lat or pixels) around `b`, with `margin` extents around. */
export function makeGrid(b: Bounds, mode: CoordMode, margin = 1): Grid {
  const [cx, cy] = boundsCenter(b);
  // Work in a local metric (or pixel) frame centred on the data.
  const [sx, sy] = mode === 'geo' ? metersPerDegree(cy) : [1, 1];
  const w = (b[2] - b[0]) * sx;
  const h = (b[3] - b[1]) * sy;
  const step = gridStep(Math.max(w, h, mode === 'geo' ? 20 : 10));
  const half = Math.max(w, h) / 2 + Math.max(w, h, step * 4) * margin;
  const n = Math.ceil(half / step);
  const lines: GridLine[] = [];
  const toData = (x: number, y: number): Position2 => [cx + x / sx, cy + y / sy];
  // Snap the local frame so that grid lines fall on multiples of the step from the centre.
  for (let i = -n; i <= n; i++) {
    const v = i * step;
    const major = i % 5 === 0;
    lines.push({source: toData(v, -n * step), target: toData(v, n * step), major});
    lines.push({source: toData(-n * step, v), target: toData(n * step, v), major});
  }
  return {lines, step, unit: mode === 'geo' ? 'm' : 'px'};
}

/** Closed outline of a bounds rectangle (for the extent layer). */
export function boundsRing(b: Bounds): Position2[] {
  return [
    [b[0], b[1]],
    [b[2], b[1]],
    [b[2], b[3]],
    [b[0], b[3]],
    [b[0], b[1]],
  ];
}
