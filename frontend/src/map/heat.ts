/** Speed and traffic heatmaps: the API's cells (`GET /api/v1/heatmap`) ready to draw. */
import type {HeatmapCollection} from '../api/types';
import {
  type Domain,
  niceMax,
  type RGB,
  type RGBA,
  rampColor,
  speedColor,
  speedDomain,
} from './colors';
import {KMH, type Position2} from './rows';

/** What a cell's colour shows: its 85th-percentile speed, or how many vehicles drove through. */
export type HeatMetric = 'speed' | 'traffic';

export interface HeatCell {
  id: string;
  polygon: Position2[];
  vehicles: number;
  samples: number;
  /** vehicle-seconds in the cell */
  dwellS: number | null;
  /** km/h */
  p85: number | null;
  /** km/h */
  mean: number | null;
}

/**
 * Few → many vehicles: deep blue, violet, magenta, orange, pale yellow. Apart from the speed
 * ramp (red is slow there), so the two heatmaps are not read one for the other.
 */
export const TRAFFIC_RAMP: readonly RGB[] = [
  [40, 60, 160],
  [110, 60, 180],
  [190, 60, 160],
  [245, 120, 70],
  [250, 225, 120],
];

function kmh(v: number | null | undefined): number | null {
  return v === null || v === undefined || !Number.isFinite(v) ? null : v * KMH.factor;
}

/** Cells with their polygon in the map's coordinates (lon/lat, or image pixels) and km/h. */
export function heatCells(fc: HeatmapCollection): HeatCell[] {
  const out: HeatCell[] = [];
  for (const f of fc.features) {
    const p = f.properties;
    const ring = f.geometry ? f.geometry.coordinates[0] : p.pixel_polygon;
    if (!ring || ring.length < 4) continue;
    out.push({
      id: f.id ?? `${p.i},${p.j}`,
      polygon: ring.map(([x, y]) => [x, y] as Position2),
      vehicles: p.vehicles,
      samples: p.samples,
      dwellS: p.dwell_s,
      p85: kmh(p.p85_speed_mps),
      mean: kmh(p.mean_speed_mps),
    });
  }
  return out;
}

/** True when the cells carry speeds (georeferenced jobs). */
export function hasSpeeds(cells: readonly HeatCell[]): boolean {
  return cells.some((c) => c.p85 !== null);
}

/**
 * Colour domain: for speeds the tracks' rule (98th percentile, rounded up, at least 20 km/h);
 * for traffic 0 to the busiest cell's vehicles, rounded up (at least 5).
 */
export function heatDomain(cells: readonly HeatCell[], metric: HeatMetric): Domain {
  if (metric === 'speed') return speedDomain(cells.map((c) => c.p85));
  let max = 0;
  for (const c of cells) max = Math.max(max, c.vehicles);
  return [0, niceMax(Math.max(max, 5))];
}

/** Fill colour of one cell. */
export function heatColor(cell: HeatCell, metric: HeatMetric, domain: Domain, alpha = 215): RGBA {
  if (metric === 'speed') return speedColor(cell.p85, domain, alpha);
  const [lo, hi] = domain;
  return [...rampColor(hi > lo ? (cell.vehicles - lo) / (hi - lo) : 0, TRAFFIC_RAMP), alpha];
}
