/**
 * GeoJSON FeatureCollection from GET /api/v1/tracks → flat rows the layers draw.
 *
 * Two coordinate modes:
 *  - 'geo': geometry is a lon/lat LineString; speeds in m/s (displayed in km/h).
 *  - 'pixel': geometry is null (the job was not georeferenced); `properties.pixel_path` in image
 *    pixels, image y down, drawn in an OrthographicView. Speeds are m/s when the API still sends
 *    them, otherwise derived from the pixel path in px/s.
 */
import type {TrackCollection, TrackFeature} from '../api/types';

export type CoordMode = 'geo' | 'pixel';
export type Position2 = [number, number];

export interface SpeedUnit {
  /** label in the legend and tooltips */
  label: 'km/h' | 'px/s';
  /** multiply the base unit (m/s or px/s) by this to get the label's unit */
  factor: number;
}

export const KMH: SpeedUnit = {label: 'km/h', factor: 3.6};
export const PXS: SpeedUnit = {label: 'px/s', factor: 1};

export interface TrackRow {
  id: string;
  scanlineId: string;
  movement: string | null;
  path: Position2[];
  /** seconds, one per vertex, non-decreasing */
  times: number[];
  /** per vertex, in display units (km/h or px/s); null where unknown */
  speeds: (number | null)[];
  /**
   * per vertex: measured on the STmap (true) or inferred, i.e. bridged or extrapolated (false);
   * null when the API did not say
   */
  measured: boolean[] | null;
  /** per vertex: distance along the scanline from its first point (px); null when not sent */
  s: number[] | null;
  /** share of the track's points (before decimation) that were measured, null when unknown */
  measuredFrac: number | null;
  /** mean speed in display units */
  meanSpeed: number | null;
  /** seconds from the scanline's first to its last point (null: not both inside the clip) */
  travelTime: number | null;
  tStart: number;
  tEnd: number;
  nPoints: number;
}

export interface TrackSet {
  mode: CoordMode;
  unit: SpeedUnit;
  rows: TrackRow[];
  /** features dropped because they had neither a usable geometry nor a usable pixel path */
  skipped: number;
}

const EARTH_RADIUS_M = 6371008.8;

/** Great-circle distance in metres between two lon/lat points. */
export function haversineM(a: Position2, b: Position2): number {
  const rad = Math.PI / 180;
  const dLat = (b[1] - a[1]) * rad;
  const dLon = (b[0] - a[0]) * rad;
  const s =
    Math.sin(dLat / 2) ** 2 + Math.cos(a[1] * rad) * Math.cos(b[1] * rad) * Math.sin(dLon / 2) ** 2;
  return 2 * EARTH_RADIUS_M * Math.asin(Math.min(1, Math.sqrt(s)));
}

export function euclid(a: Position2, b: Position2): number {
  return Math.hypot(b[0] - a[0], b[1] - a[1]);
}

/**
 * Per-vertex speed from positions and times in distance units per second: path length over a
 * centred window of about `windowS` seconds (at least one step each side, one-sided at the ends),
 * which smooths the jitter of integer pixel positions. Vertices with no time progress get null.
 */
export function derivedSpeeds(
  path: readonly Position2[],
  times: readonly number[],
  distance: (a: Position2, b: Position2) => number,
  windowS = 0.5,
): (number | null)[] {
  const n = path.length;
  const out: (number | null)[] = new Array(n).fill(null);
  if (n < 2) return out;
  // cumulative path length
  const cum = new Float64Array(n);
  for (let k = 1; k < n; k++) {
    cum[k] = (cum[k - 1] as number) + distance(path[k - 1] as Position2, path[k] as Position2);
  }
  const half = windowS / 2;
  let lo = 0;
  let hi = 0;
  for (let i = 0; i < n; i++) {
    const t = times[i] as number;
    while (lo < i && (times[lo + 1] as number) <= t - half) lo++;
    if (hi < i) hi = i;
    while (hi < n - 1 && (times[hi] as number) < t + half) hi++;
    const i0 = Math.min(lo, Math.max(0, i - 1));
    const i1 = Math.max(hi, Math.min(n - 1, i + 1));
    const dt = (times[i1] as number) - (times[i0] as number);
    if (dt > 0) out[i] = ((cum[i1] as number) - (cum[i0] as number)) / dt;
  }
  return out;
}

function isFiniteNumber(x: unknown): x is number {
  return typeof x === 'number' && Number.isFinite(x);
}

function toPath(coords: unknown): Position2[] | null {
  if (!Array.isArray(coords)) return null;
  const path: Position2[] = [];
  for (const c of coords) {
    if (!Array.isArray(c) || !isFiniteNumber(c[0]) || !isFiniteNumber(c[1])) return null;
    path.push([c[0], c[1]]);
  }
  return path.length >= 2 ? path : null;
}

/** `times` if it has one finite, non-decreasing value per vertex, else evenly spaced t0..t1. */
export function vertexTimes(
  times: unknown,
  n: number,
  t0: number | null | undefined,
  t1: number | null | undefined,
): number[] {
  if (Array.isArray(times) && times.length === n && times.every(isFiniteNumber)) {
    let ok = true;
    for (let i = 1; i < n; i++) if ((times[i] as number) < (times[i - 1] as number)) ok = false;
    if (ok) return times.slice();
  }
  const a = isFiniteNumber(t0) ? t0 : 0;
  const b = isFiniteNumber(t1) && t1 > a ? t1 : a + Math.max(n - 1, 1);
  return Array.from({length: n}, (_, i) => (n === 1 ? a : a + ((b - a) * i) / (n - 1)));
}

function apiSpeeds(speeds: unknown, n: number): (number | null)[] | null {
  if (!Array.isArray(speeds) || speeds.length !== n) return null;
  const out = speeds.map((s) => (isFiniteNumber(s) ? s : null));
  return out.some((s) => s !== null) ? out : null;
}

/** One boolean per vertex, or null unless the API sent a flag for every vertex. */
export function apiMeasured(measured: unknown, n: number): boolean[] | null {
  if (!Array.isArray(measured) || measured.length !== n) return null;
  return measured.every((m) => typeof m === 'boolean') ? (measured as boolean[]).slice() : null;
}

function mean(xs: readonly (number | null)[]): number | null {
  let sum = 0;
  let count = 0;
  for (const x of xs) {
    if (x !== null) {
      sum += x;
      count++;
    }
  }
  return count ? sum / count : null;
}

export interface DecimateOptions {
  /** keep a vertex once it is this far from the last kept one (metres in geo mode, pixels) */
  minDist: number;
  /** …or this many seconds after it */
  maxGap: number;
  /** …or when its speed differs by this much (display units) */
  maxDv: number;
}

/** Display tolerances: far below what the map can show at its fitted zoom. */
export const DECIMATE_GEO: DecimateOptions = {minDist: 1, maxGap: 1, maxDv: 3};
export const DECIMATE_PIXEL: DecimateOptions = {minDist: 2, maxGap: 1, maxDv: 6};

/**
 * Indices of the vertices worth drawing: the first and last, and every vertex that moved
 * `minDist` from, or is `maxGap` seconds after, or changed speed by `maxDv` from the last kept
 * one. Trajectories sampled at the video frame rate shrink several times with no visible change;
 * kept vertices keep their own time and speed, so the replay stays on time.
 */
export function decimateIndices(
  path: readonly Position2[],
  times: readonly number[],
  speeds: readonly (number | null)[],
  distance: (a: Position2, b: Position2) => number,
  {minDist, maxGap, maxDv}: DecimateOptions,
  measured: readonly boolean[] | null = null,
): number[] {
  const n = path.length;
  if (n <= 2) return Array.from({length: n}, (_, i) => i);
  const keep = [0];
  let last = 0;
  for (let i = 1; i < n - 1; i++) {
    const sv = speeds[i] ?? null;
    const sl = speeds[last] ?? null;
    if (
      // both vertices around a change between measured and inferred, so that it stays in place
      (measured !== null && (measured[i] !== measured[i - 1] || measured[i] !== measured[i + 1])) ||
      distance(path[last] as Position2, path[i] as Position2) >= minDist ||
      (times[i] as number) - (times[last] as number) >= maxGap ||
      (sv === null) !== (sl === null) ||
      (sv !== null && sl !== null && Math.abs(sv - sl) >= maxDv)
    ) {
      keep.push(i);
      last = i;
    }
  }
  keep.push(n - 1);
  return keep;
}

/** The API's per-vertex distances along the scanline, when complete and finite. */
function vertexS(s: unknown, n: number): number[] | null {
  if (!Array.isArray(s) || s.length !== n) return null;
  return s.every(isFiniteNumber) ? (s as number[]) : null;
}

/** Which mode a collection is drawn in: geo as soon as any feature has a usable LineString. */
export function detectMode(features: readonly TrackFeature[]): CoordMode {
  return features.some((f) => f.geometry?.type === 'LineString' && toPath(f.geometry.coordinates))
    ? 'geo'
    : 'pixel';
}

function featureToRow(
  f: TrackFeature,
  mode: CoordMode,
  unit: SpeedUnit,
  index: number,
  decimate: boolean,
): TrackRow | null {
  const p = f.properties ?? ({} as TrackFeature['properties']);
  const fullPath = mode === 'geo' ? toPath(f.geometry?.coordinates) : toPath(p.pixel_path);
  if (!fullPath) return null;
  const allTimes = vertexTimes(p.times, fullPath.length, p.t_start, p.t_end);
  // Speeds: the API's (m/s) when present; else derived from the path, on the ground (m/s) in geo
  // mode or in the image (px/s) in pixel mode. A km/h legend never shows derived px/s values.
  const given = apiSpeeds(p.speeds, fullPath.length);
  let base: (number | null)[];
  if (given) {
    base = unit === KMH ? given : derivedSpeeds(fullPath, allTimes, euclid);
  } else if (mode === 'geo') {
    base = derivedSpeeds(fullPath, allTimes, haversineM);
  } else if (unit === PXS) {
    base = derivedSpeeds(fullPath, allTimes, euclid);
  } else {
    base = fullPath.map(() => null);
  }
  const allSpeeds = base.map((s) => (s === null ? null : s * unit.factor));
  const meanGiven = given && unit === KMH && isFiniteNumber(p.mean_speed_mps);
  const meanSpeed = meanGiven ? (p.mean_speed_mps as number) * unit.factor : mean(allSpeeds);
  const allMeasured = apiMeasured(p.measured, fullPath.length);
  const measuredFrac = allMeasured
    ? allMeasured.filter(Boolean).length / Math.max(1, allMeasured.length)
    : null;
  let path = fullPath;
  let times = allTimes;
  let speeds = allSpeeds;
  let measured = allMeasured;
  const allS = vertexS(p.s_px, fullPath.length);
  let sPx = allS;
  if (decimate) {
    const dist = mode === 'geo' ? haversineM : euclid;
    const opts = mode === 'geo' ? DECIMATE_GEO : DECIMATE_PIXEL;
    const keep = decimateIndices(fullPath, allTimes, allSpeeds, dist, opts, allMeasured);
    if (keep.length < fullPath.length) {
      path = keep.map((i) => fullPath[i] as Position2);
      times = keep.map((i) => allTimes[i] as number);
      speeds = keep.map((i) => allSpeeds[i] ?? null);
      measured = allMeasured ? keep.map((i) => allMeasured[i] as boolean) : null;
      sPx = allS ? keep.map((i) => allS[i] as number) : null;
    }
  }
  return {
    id: String(p.track_id ?? f.id ?? `track-${index}`),
    scanlineId: String(p.scanline_id ?? ''),
    movement: p.movement ?? null,
    path,
    times,
    speeds,
    measured,
    s: sPx,
    measuredFrac,
    meanSpeed,
    travelTime: isFiniteNumber(p.travel_time_s) ? p.travel_time_s : null,
    tStart: times[0] as number,
    tEnd: times[times.length - 1] as number,
    nPoints: isFiniteNumber(p.n_points) ? p.n_points : fullPath.length,
  };
}

/** The speed unit of a collection: km/h except in pixel mode when the API sent no speeds. */
export function detectUnit(features: readonly TrackFeature[], mode: CoordMode): SpeedUnit {
  if (mode === 'geo') return KMH;
  const anyGiven = features.some((f) => {
    const path = toPath(f.properties?.pixel_path);
    return path !== null && apiSpeeds(f.properties?.speeds, path.length) !== null;
  });
  return anyGiven ? KMH : PXS;
}

/** Convert the API's FeatureCollection into rows plus their coordinate mode and speed unit. */
export function collectionToTrackSet(
  fc: TrackCollection | null | undefined,
  {decimate = true}: {decimate?: boolean} = {},
): TrackSet {
  const features = Array.isArray(fc?.features) ? fc.features : [];
  const mode = detectMode(features);
  const unit = detectUnit(features, mode);
  const rows: TrackRow[] = [];
  let skipped = 0;
  features.forEach((f, i) => {
    const row = featureToRow(f, mode, unit, i, decimate);
    if (row) rows.push(row);
    else skipped++;
  });
  return {mode, unit, rows, skipped};
}

/** [tMin, tMax] over all rows (0, 0 when empty). */
export function timeExtent(rows: readonly TrackRow[]): [number, number] {
  let lo = Number.POSITIVE_INFINITY;
  let hi = Number.NEGATIVE_INFINITY;
  for (const r of rows) {
    if (r.tStart < lo) lo = r.tStart;
    if (r.tEnd > hi) hi = r.tEnd;
  }
  return Number.isFinite(lo) ? [lo, hi] : [0, 0];
}

/** Interpolated position and speed of a row at time t, or null outside [tStart, tEnd]. */
export function positionAt(
  row: TrackRow,
  t: number,
): {position: Position2; speed: number | null; measured: boolean | null} | null {
  const {times, path, speeds} = row;
  if (t < row.tStart || t > row.tEnd) return null;
  let lo = 0;
  let hi = times.length - 1;
  while (hi - lo > 1) {
    const mid = (lo + hi) >> 1;
    if ((times[mid] as number) <= t) lo = mid;
    else hi = mid;
  }
  const t0 = times[lo] as number;
  const t1 = times[hi] as number;
  const f = t1 > t0 ? Math.min(1, Math.max(0, (t - t0) / (t1 - t0))) : 0;
  const a = path[lo] as Position2;
  const b = path[hi] as Position2;
  const sa = speeds[lo] ?? null;
  const sb = speeds[hi] ?? null;
  return {
    position: [a[0] + (b[0] - a[0]) * f, a[1] + (b[1] - a[1]) * f],
    speed: sa !== null && sb !== null ? sa + (sb - sa) * f : (sa ?? sb),
    // the segment is inferred when either of its vertices is (a bridge starts after the last
    // measured vertex and ends at the next one)
    measured: row.measured ? (row.measured[lo] as boolean) && (row.measured[hi] as boolean) : null,
  };
}
