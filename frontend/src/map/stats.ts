import type {TrackRow} from './rows';

export interface ScanlineStat {
  id: string;
  movement: string | null;
  count: number;
  /** mean of the tracks' mean speeds (display units), null when none is known */
  meanSpeed: number | null;
}

/** Per-scanline track counts and mean speeds, sorted by scanline id. */
export function scanlineStats(rows: readonly TrackRow[]): ScanlineStat[] {
  const by = new Map<string, {movement: string | null; count: number; sum: number; n: number}>();
  for (const r of rows) {
    const s = by.get(r.scanlineId) ?? {movement: r.movement, count: 0, sum: 0, n: 0};
    s.count++;
    if (r.meanSpeed !== null && Number.isFinite(r.meanSpeed)) {
      s.sum += r.meanSpeed;
      s.n++;
    }
    by.set(r.scanlineId, s);
  }
  return [...by.entries()]
    .sort(([a], [b]) => a.localeCompare(b, undefined, {numeric: true}))
    .map(([id, s]) => ({
      id,
      movement: s.movement,
      count: s.count,
      meanSpeed: s.n ? s.sum / s.n : null,
    }));
}

/** The video frame size [width, height] from a job summary, when it has one. */
export function frameSize(
  summary: Record<string, unknown> | null | undefined,
): [number, number] | null {
  const w = summary?.width;
  const h = summary?.height;
  return typeof w === 'number' && typeof h === 'number' && w > 0 && h > 0 ? [w, h] : null;
}

function fmt(v: number): string {
  return String(Number(v.toFixed(2)));
}

/**
 * A few facts from a job's free-form summary for the info card: the known keys of the worker's
 * summary first (frame size, fps, frames, processing time), then other scalars, up to `max`.
 */
export function summaryFacts(
  summary: Record<string, unknown> | null | undefined,
  max = 4,
): [string, string][] {
  if (!summary) return [];
  const facts: [string, string][] = [];
  const used = new Set<string>();
  const size = frameSize(summary);
  if (size) {
    facts.push(['video', `${size[0]}×${size[1]}`]);
    used.add('width').add('height');
  }
  const known: [string, string, (v: number) => string][] = [
    ['fps', 'fps', fmt],
    ['frames', 'frames', fmt],
    ['processing_s', 'processed in', (v) => `${fmt(v)} s`],
  ];
  for (const [key, label, f] of known) {
    const v = summary[key];
    if (typeof v === 'number' && Number.isFinite(v)) facts.push([label, f(v)]);
    used.add(key);
  }
  for (const [k, v] of Object.entries(summary)) {
    if (used.has(k) || k === 'georeferenced' || k === 'progress_reported') continue;
    if (typeof v === 'number' && Number.isFinite(v)) facts.push([k.replace(/_/g, ' '), fmt(v)]);
  }
  return facts.slice(0, max);
}

/** One warning the worker stored with a job (see docs/contracts.md, job summary). */
export interface JobWarning {
  scanline: string;
  code: string;
  message: string;
}

/**
 * The warnings in a job's summary (scanlines drawn against the traffic, first points too
 * coarse), skipping entries that are not well formed: the summary is free-form JSON.
 */
export function summaryWarnings(summary: Record<string, unknown> | null | undefined): JobWarning[] {
  const raw = summary?.warnings;
  if (!Array.isArray(raw)) return [];
  const out: JobWarning[] = [];
  for (const w of raw) {
    if (typeof w !== 'object' || w === null) continue;
    const {scanline_id: scanline, code, message} = w as Record<string, unknown>;
    if (typeof message !== 'string' || !message) continue;
    out.push({
      scanline: typeof scanline === 'string' ? scanline : '',
      code: typeof code === 'string' ? code : '',
      message,
    });
  }
  return out;
}
