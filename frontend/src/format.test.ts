import {describe, expect, it} from 'vitest';
import {
  formatClock,
  formatCoord,
  formatDuration,
  formatPercent,
  formatRelative,
  formatSeconds,
  formatSpeed,
  parseTime,
  shortId,
} from './format';

describe('formatters', () => {
  it('reads naive API timestamps as UTC', () => {
    expect(parseTime('2026-12-13T08:00:00')).toBe(Date.UTC(2026, 11, 13, 8));
    expect(parseTime('2026-12-13T08:00:00.250')).toBe(Date.UTC(2026, 11, 13, 8, 0, 0, 250));
    expect(parseTime('2026-12-13T08:00:00Z')).toBe(Date.UTC(2026, 11, 13, 8));
    expect(parseTime('2026-12-13T09:00:00+01:00')).toBe(Date.UTC(2026, 11, 13, 8));
    expect(parseTime('nonsense')).toBeNull();
    expect(parseTime(null)).toBeNull();
  });

  it('formats durations, clocks and relative times', () => {
    expect(formatSeconds(12.34)).toBe('12.3 s');
    expect(formatSeconds(84)).toBe('1:24.0');
    expect(formatClock(132.46)).toBe('02:12.5');
    expect(formatClock(Number.NaN)).toBe('--:--.-');
    expect(formatDuration('2026-12-13T08:00:00Z', '2026-12-13T08:01:24Z')).toBe('1:24.0');
    expect(formatDuration(null, '2026-12-13T08:01:24Z')).toBe('—');
    const now = Date.UTC(2026, 11, 13, 9);
    expect(formatRelative('2026-12-13T08:59:50Z', now)).toBe('just now');
    expect(formatRelative('2026-12-13T08:30:00Z', now)).toBe('30 min ago');
    expect(formatRelative('2026-12-13T06:00:00Z', now)).toBe('3 h ago');
  });

  it('formats speeds, ids, percentages and coordinates', () => {
    expect(formatSpeed(36.04, 'km/h')).toBe('36.0 km/h');
    expect(formatSpeed(null, 'km/h')).toBe('—');
    expect(shortId('3f9c2a71e0d84b5c')).toBe('3f9c2a71');
    expect(shortId(null)).toBe('—');
    expect(formatPercent(0.423)).toBe('42%');
    expect(formatPercent(2)).toBe('100%');
    expect(formatCoord(-74.4461, 40.4963)).toBe('40.4963° N, 74.4461° W');
    expect(formatCoord(null, 1)).toBe('—');
  });
});
