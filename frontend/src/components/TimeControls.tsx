import {formatClock} from '../format';

export const RATES = [1, 2, 5, 10] as const;
export type Rate = (typeof RATES)[number];

export interface TimeControlsProps {
  t0: number;
  t1: number;
  time: number;
  playing: boolean;
  replay: boolean;
  rate: Rate;
  onTime: (t: number) => void;
  onPlay: (playing: boolean) => void;
  onRate: (rate: Rate) => void;
  onShowAll: () => void;
}

/** Play/pause, a time slider over the tracks' time span, the replay rate and "show all". */
export function TimeControls(p: TimeControlsProps) {
  const span = Math.max(p.t1 - p.t0, 1e-3);
  const step = span > 120 ? 0.5 : 0.1;
  return (
    <div className="timebar overlay" data-testid="time-controls" data-overlay="">
      <button
        type="button"
        className="timebar__play"
        data-testid="play-button"
        aria-label={p.playing ? 'Pause replay' : 'Play replay'}
        title={p.playing ? 'Pause (space)' : 'Replay the trajectories (space)'}
        onClick={() => p.onPlay(!p.playing)}
      >
        {p.playing ? (
          <svg viewBox="0 0 16 16" aria-hidden="true">
            <rect x="3.5" y="2.5" width="3" height="11" rx="1" />
            <rect x="9.5" y="2.5" width="3" height="11" rx="1" />
          </svg>
        ) : (
          <svg viewBox="0 0 16 16" aria-hidden="true">
            <path d="M4 2.6v10.8c0 .5.5.8.9.5l8.3-5.4a.6.6 0 0 0 0-1L4.9 2.1c-.4-.3-.9 0-.9.5z" />
          </svg>
        )}
      </button>
      <span
        className={`timebar__clock mono${p.replay ? '' : ' timebar__clock--all'}`}
        data-testid="time-label"
        title={p.replay ? 'Replay time (video seconds)' : 'All trajectories shown'}
      >
        {p.replay ? formatClock(p.time) : 'ALL'}
      </span>
      <input
        className="timebar__slider"
        type="range"
        data-testid="time-slider"
        aria-label="Replay time (s)"
        min={p.t0}
        max={p.t1}
        step={step}
        value={p.replay ? p.time : p.t1}
        style={{
          ['--fill' as string]: `${(((p.replay ? p.time : p.t1) - p.t0) / span) * 100}%`,
        }}
        onChange={(e) => p.onTime(Number(e.target.value))}
      />
      <span className="timebar__clock timebar__clock--end mono">{formatClock(p.t1)}</span>
      <select
        className="timebar__rate"
        aria-label="Replay speed"
        data-testid="rate-select"
        value={p.rate}
        onChange={(e) => p.onRate(Number(e.target.value) as Rate)}
      >
        {RATES.map((r) => (
          <option key={r} value={r}>
            {r}×
          </option>
        ))}
      </select>
      <button
        type="button"
        className="btn btn--ghost btn--small"
        data-testid="show-all"
        disabled={!p.replay}
        onClick={p.onShowAll}
        title="Show every trajectory in full"
      >
        Show all
      </button>
    </div>
  );
}
