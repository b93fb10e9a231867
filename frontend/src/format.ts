/** Small display formatters shared by the panel, the map overlays and the tooltip. */

export function shortId(id: string | null | undefined, n = 8): string {
  if (!id) return '—';
  return id.length > n ? id.slice(0, n) : id;
}

export function formatSeconds(s: number): string {
  if (!Number.isFinite(s)) return '—';
  if (Math.abs(s) < 60) return `${s.toFixed(1)} s`;
  const m = Math.floor(s / 60);
  const rest = s - m * 60;
  return `${m}:${rest.toFixed(1).padStart(4, '0')}`;
}

export function formatClock(s: number): string {
  if (!Number.isFinite(s)) return '--:--.-';
  const sign = s < 0 ? '-' : '';
  const a = Math.abs(s);
  const m = Math.floor(a / 60);
  return `${sign}${String(m).padStart(2, '0')}:${(a - m * 60).toFixed(1).padStart(4, '0')}`;
}

export function formatSpeed(v: number | null | undefined, unit: string): string {
  if (v === null || v === undefined || !Number.isFinite(v)) return '—';
  return `${v.toFixed(v >= 100 ? 0 : 1)} ${unit}`;
}

/** Epoch ms of an ISO stamp; a stamp without a zone (naive UTC from the API) is read as UTC. */
export function parseTime(iso: string | null | undefined): number | null {
  if (!iso) return null;
  const zoned = /(Z|[+-]\d\d:?\d\d)$/i.test(iso) || !iso.includes('T') ? iso : `${iso}Z`;
  const t = Date.parse(zoned);
  return Number.isFinite(t) ? t : null;
}

/** "just now", "5 min ago", "3 h ago", else a short date. */
export function formatRelative(iso: string | null | undefined, now = Date.now()): string {
  const t = parseTime(iso);
  if (t === null) return '—';
  const s = Math.round((now - t) / 1000);
  if (s < 45) return 'just now';
  if (s < 3600) return `${Math.round(s / 60)} min ago`;
  if (s < 86400) return `${Math.round(s / 3600)} h ago`;
  return new Date(t).toLocaleDateString(undefined, {month: 'short', day: 'numeric'});
}

export function formatDateTime(iso: string | null | undefined): string {
  const t = parseTime(iso);
  if (t === null) return '—';
  return new Date(t).toLocaleString(undefined, {
    year: 'numeric',
    month: 'short',
    day: 'numeric',
    hour: '2-digit',
    minute: '2-digit',
    second: '2-digit',
  });
}

/** Wall time between two ISO stamps, "—" if either is missing. */
export function formatDuration(from: string | null | undefined, to: string | null | undefined) {
  const a = parseTime(from);
  const b = parseTime(to);
  if (a === null || b === null || b < a) return '—';
  return formatSeconds((b - a) / 1000);
}

export function formatPercent(p: number | null | undefined): string {
  if (p === null || p === undefined || !Number.isFinite(p)) return '—';
  return `${Math.round(Math.min(1, Math.max(0, p)) * 100)}%`;
}

export function formatCoord(lon: number | null, lat: number | null): string {
  if (lon === null || lat === null || !Number.isFinite(lon) || !Number.isFinite(lat)) return '—';
  const ns = lat >= 0 ? 'N' : 'S';
  const ew = lon >= 0 ? 'E' : 'W';
  return `${Math.abs(lat).toFixed(4)}° ${ns}, ${Math.abs(lon).toFixed(4)}° ${ew}`;
}
