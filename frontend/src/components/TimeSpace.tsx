import {useMemo} from 'react';
import type {Domain} from '../map/colors';
import type {TrackRow} from '../map/rows';
import {timeSpace} from '../map/timespace';

export interface TimeSpaceProps {
  rows: readonly TrackRow[];
  scanlineId: string;
  t0: number;
  t1: number;
  domain: Domain;
  /** the replay's clock, drawn as a vertical line while the replay runs */
  time: number | null;
  onClose: () => void;
}

const W = 520;
const H = 210;
const M = {left: 46, right: 12, top: 10, bottom: 28};

/**
 * Time–space diagram of one scanline (as NGSIM and the seed's STmaps draw it): each vehicle's
 * front position along the scanline (px from its first point, entry at the top) over time,
 * coloured by mean speed; bridged and extrapolated stretches dashed.
 */
export function TimeSpace({rows, scanlineId, t0, t1, domain, time, onClose}: TimeSpaceProps) {
  const pw = W - M.left - M.right;
  const ph = H - M.top - M.bottom;
  const ts = useMemo(
    () => timeSpace(rows, scanlineId, {width: pw, height: ph, t0, t1, domain}),
    [rows, scanlineId, pw, ph, t0, t1, domain],
  );
  return (
    <div
      className="tsd overlay"
      data-overlay=""
      data-testid="tsd"
      data-scanline={scanlineId}
      data-tracks={ts.tracks}
      data-paths={ts.paths.length}
    >
      <div className="tsd__head">
        <span className="legend__title">
          Time–space <span className="legend__unit">{scanlineId || '—'}</span>
        </span>
        <span className="muted">
          {ts.tracks} track{ts.tracks === 1 ? '' : 's'} · dashed = inferred
        </span>
        <button type="button" className="tsd__close" aria-label="Close" onClick={onClose}>
          ×
        </button>
      </div>
      <svg
        width={W}
        height={H}
        viewBox={`0 0 ${W} ${H}`}
        role="img"
        aria-label={`Time-space diagram of ${scanlineId}`}
      >
        <g transform={`translate(${M.left},${M.top})`}>
          {ts.tTicks.map((t) => (
            <g key={`t${t}`} transform={`translate(${ts.x(t)},0)`}>
              <line y2={ph} className="tsd__grid" />
              <text y={ph + 16} className="tsd__tick" textAnchor="middle">
                {t}
              </text>
            </g>
          ))}
          {ts.sTicks.map((s) => (
            <g key={`s${s}`} transform={`translate(0,${ts.y(s)})`}>
              <line x2={pw} className="tsd__grid" />
              <text x={-6} dy="0.32em" className="tsd__tick" textAnchor="end">
                {s}
              </text>
            </g>
          ))}
          {ts.paths.map((p) => (
            <path
              key={p.key}
              d={p.d}
              stroke={p.color}
              className={p.inferred ? 'tsd__path tsd__path--inferred' : 'tsd__path'}
            />
          ))}
          {time !== null && time >= t0 && time <= t1 ? (
            <line x1={ts.x(time)} x2={ts.x(time)} y2={ph} className="tsd__now" />
          ) : null}
          <text x={pw} y={ph + 26} className="tsd__axis" textAnchor="end">
            time (s)
          </text>
          <text
            transform={`translate(${-38},0) rotate(-90)`}
            className="tsd__axis"
            textAnchor="end"
          >
            px along the scanline ↓
          </text>
        </g>
      </svg>
    </div>
  );
}
