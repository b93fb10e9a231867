/** Speed colour ramp shared by the layers, the legend and the e2e pixel check. */
import rampJson from './speed-ramp.json';

export type RGB = [number, number, number];
export type RGBA = [number, number, number, number];

/**
 * Slow → fast: red, orange, amber, lime, teal. Saturated and bright so that every stop stands out
 * from the dark, grey map background. The stops live in speed-ramp.json because the e2e smoke
 * test (plain Node) counts screenshot pixels of exactly these colours.
 */
export const SPEED_RAMP: readonly RGB[] = rampJson.stops as RGB[];

/** Neutral colour for vertices whose speed is unknown. */
export const NO_SPEED_COLOR: RGB = [148, 160, 176];

export function clamp01(t: number): number {
  return Math.min(1, Math.max(0, t));
}

/** Linear interpolation along the ramp; t in [0, 1] (clamped; NaN → first stop). */
export function rampColor(t: number, ramp: readonly RGB[] = SPEED_RAMP): RGB {
  const last = ramp.length - 1;
  const x = Number.isFinite(t) ? clamp01(t) * last : 0;
  const i = Math.min(Math.floor(x), last - 1);
  const f = x - i;
  const a = ramp[i] as RGB;
  const b = ramp[i + 1] as RGB;
  return [
    Math.round(a[0] + (b[0] - a[0]) * f),
    Math.round(a[1] + (b[1] - a[1]) * f),
    Math.round(a[2] + (b[2] - a[2]) * f),
  ];
}

export type Domain = readonly [number, number];

/** Colour of one speed value (display units) in a domain; null/NaN → NO_SPEED_COLOR. */
export function speedColor(value: number | null | undefined, domain: Domain, alpha = 255): RGBA {
  if (value === null || value === undefined || !Number.isFinite(value)) {
    return [...NO_SPEED_COLOR, alpha];
  }
  const [lo, hi] = domain;
  const t = hi > lo ? (value - lo) / (hi - lo) : 0;
  return [...rampColor(t), alpha];
}

const ROUND_MANTISSAS = [1, 1.5, 2, 2.5, 3, 4, 5, 6, 8];

function mantissa(x: number): number {
  return x / 10 ** Math.floor(Math.log10(x) + 1e-9);
}

/** True for 1, 1.5, 2, 2.5, 3, 4, 5, 6, 8 × 10^n (up to float noise). */
export function isRound(x: number): boolean {
  if (!(x > 0) || !Number.isFinite(x)) return false;
  const m = mantissa(x);
  return ROUND_MANTISSAS.some((r) => Math.abs(m - r) < 1e-6) || Math.abs(m - 10) < 1e-6;
}

/** Smallest legend maximum ≥ x that splits into 4, 5, 3 or 6 round steps (20, 30, 40, 50, 60, 80, 100…). */
export function niceMax(x: number): number {
  if (!(x > 0) || !Number.isFinite(x)) return 1;
  const exp = 10 ** Math.floor(Math.log10(x));
  for (const e of [exp, exp * 10]) {
    for (const m of [1, 1.2, 1.5, 2, 2.5, 3, 4, 5, 6, 8, 10]) {
      const v = m * e;
      if (v >= x - 1e-9 * e && tickStep(v) !== null) return Number(v.toPrecision(12));
    }
  }
  return 10 * exp;
}

function tickStep(max: number): number | null {
  for (const count of [4, 5, 3, 6]) {
    const step = max / count;
    if (isRound(step)) return step;
  }
  return null;
}

/** p-th quantile (0..1) of the finite values, linear interpolation; null when there are none. */
export function quantile(values: Iterable<number | null | undefined>, p: number): number | null {
  const xs: number[] = [];
  for (const v of values) if (v !== null && v !== undefined && Number.isFinite(v)) xs.push(v);
  if (xs.length === 0) return null;
  xs.sort((a, b) => a - b);
  const pos = clamp01(p) * (xs.length - 1);
  const lo = Math.floor(pos);
  const hi = Math.ceil(pos);
  return (xs[lo] as number) + ((xs[hi] as number) - (xs[lo] as number)) * (pos - lo);
}

/**
 * Legend / colouring domain [0, max] in display units: the 98th percentile of all vertex speeds
 * rounded up to a nice legend maximum, at least `minMax` so that a queue of stopped cars is not
 * painted as "fast".
 */
export function speedDomain(values: Iterable<number | null | undefined>, minMax = 20): Domain {
  const p = quantile(values, 0.98);
  return [0, niceMax(Math.max(p ?? 0, minMax))];
}

/** Legend ticks from 0 to the domain maximum in 3–6 round steps (both ends included). */
export function legendTicks(domain: Domain): number[] {
  const [lo, hi] = domain;
  if (!(hi > lo)) return [lo];
  const step = tickStep(hi - lo) ?? (hi - lo) / 4;
  const n = Math.round((hi - lo) / step);
  return Array.from({length: n + 1}, (_, i) => Number((lo + i * step).toPrecision(12)));
}

export function rgbCss([r, g, b]: readonly number[]): string {
  return `rgb(${r}, ${g}, ${b})`;
}

/** CSS linear-gradient of the ramp, left (slow) to right (fast). */
export function rampGradientCss(ramp: readonly RGB[] = SPEED_RAMP): string {
  const stops = ramp.map((c, i) => `${rgbCss(c)} ${((i / (ramp.length - 1)) * 100).toFixed(1)}%`);
  return `linear-gradient(90deg, ${stops.join(', ')})`;
}
