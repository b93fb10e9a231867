/** Time–space diagram of one scanline: each vehicle's front position along it over time. */
import {type Domain, legendTicks, niceMax, rgbCss, speedColor} from './colors';
import type {TrackRow} from './rows';

export interface TsdPath {
  /** track id, with the run's index when a track is split into measured / inferred runs */
  key: string;
  trackId: string;
  /** SVG path data in the plot's pixels */
  d: string;
  color: string;
  /** bridged or extrapolated (drawn dashed) */
  inferred: boolean;
}

export interface TimeSpace {
  paths: TsdPath[];
  /** tracks drawn (those of the scanline that carry positions along it) */
  tracks: number;
  sMax: number;
  tTicks: number[];
  sTicks: number[];
  x: (t: number) => number;
  y: (s: number) => number;
}

const TIME_STEPS = [1, 2, 5, 10, 15, 30, 60, 120, 300, 600, 900, 1800, 3600];

/** Round time ticks from t0 to t1, at most `max` intervals apart. */
export function timeTicks(t0: number, t1: number, max = 6): number[] {
  const span = t1 - t0;
  if (!(span > 0)) return [t0];
  const step = TIME_STEPS.find((s) => span / s <= max) ?? span / max;
  const out: number[] = [];
  for (let t = Math.ceil(t0 / step) * step; t <= t1 + 1e-9; t += step)
    out.push(Number(t.toFixed(6)));
  return out;
}

/**
 * The scanline's tracks as SVG paths: x is time from `t0` to `t1` over `width`, y the distance
 * along the scanline from 0 (its first point, top, as in the STmaps) to a round maximum over
 * `height`. A track is split where it changes between measured and inferred (a segment is
 * inferred when either end is), the runs sharing their boundary vertex; its colour is its mean
 * speed on the map's ramp.
 */
export function timeSpace(
  rows: readonly TrackRow[],
  scanlineId: string,
  opts: {width: number; height: number; t0: number; t1: number; domain: Domain},
): TimeSpace {
  const {width, height, t0, t1, domain} = opts;
  const mine = rows.filter((r) => r.scanlineId === scanlineId && r.s !== null);
  let top = 0;
  for (const r of mine) for (const s of r.s ?? []) top = Math.max(top, s);
  const sMax = niceMax(Math.max(top, 10));
  const span = t1 > t0 ? t1 - t0 : 1;
  const x = (t: number) => ((t - t0) / span) * width;
  const y = (s: number) => (s / sMax) * height;
  const paths: TsdPath[] = [];
  for (const r of mine) {
    const s = r.s as number[];
    const color = rgbCss(speedColor(r.meanSpeed, domain));
    const n = Math.min(s.length, r.times.length);
    if (n < 2) continue;
    const inf = (k: number) => r.measured !== null && r.measured[k] === false;
    // a segment is inferred when either of its vertices is
    const kindOf = (k: number) => inf(k - 1) || inf(k);
    const emit = (i0: number, i1: number, inferred: boolean) => {
      let d = '';
      for (let k = i0; k <= i1; k++) {
        const px = x(r.times[k] as number).toFixed(1);
        d += `${k === i0 ? 'M' : 'L'}${px} ${y(s[k] as number).toFixed(1)}`;
      }
      paths.push({key: `${r.id}:${i0}`, trackId: r.id, d, color, inferred});
    };
    let runStart = 0;
    let runKind = kindOf(1);
    for (let k = 2; k < n; k++) {
      const kind = kindOf(k);
      if (kind !== runKind) {
        emit(runStart, k - 1, runKind);
        runStart = k - 1;
        runKind = kind;
      }
    }
    emit(runStart, n - 1, runKind);
  }
  return {
    paths,
    tracks: mine.length,
    sMax,
    tTicks: timeTicks(t0, t1),
    sTicks: legendTicks([0, sMax]),
    x,
    y,
  };
}
