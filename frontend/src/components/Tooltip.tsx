import {formatSeconds, formatSpeed, shortId} from '../format';
import type {TrackRow} from '../map/rows';

export interface TooltipProps {
  row: TrackRow;
  x: number;
  y: number;
  /** size of the map, to keep the card inside it */
  bounds?: {width: number; height: number};
  unit: string;
  /** speed at the hovered head during replay */
  speedNow?: number | null;
  /** whether the hovered head is measured (false: bridged or extrapolated) */
  measuredNow?: boolean | null;
}

/** Hover card for a trajectory: id, scanline, mean speed, time span. */
export function Tooltip({row, x, y, bounds, unit, speedNow, measuredNow}: TooltipProps) {
  // Flip to the other side of the cursor near the right and bottom edges.
  const left = bounds && x + 250 > bounds.width ? x - 14 - 236 : x + 14;
  const top = bounds && y + 180 > bounds.height ? y - 14 - 160 : y + 14;
  return (
    <div
      className="tooltip"
      data-testid="tooltip"
      data-overlay=""
      style={{left: Math.max(4, left), top: Math.max(4, top)}}
    >
      <div className="tooltip__title mono" title={row.id}>
        Track {shortId(row.id, 12)}
      </div>
      <dl className="tooltip__grid">
        <dt>Scanline</dt>
        <dd>{row.scanlineId || '—'}</dd>
        {row.movement ? (
          <>
            <dt>Movement</dt>
            <dd>{row.movement}</dd>
          </>
        ) : null}
        <dt>Mean speed</dt>
        <dd>{formatSpeed(row.meanSpeed, unit)}</dd>
        {speedNow !== undefined ? (
          <>
            <dt>Speed now</dt>
            <dd>{formatSpeed(speedNow, unit)}</dd>
          </>
        ) : null}
        {measuredNow !== undefined && measuredNow !== null ? (
          <>
            <dt>Position now</dt>
            <dd data-testid="tooltip-measured-now">
              {measuredNow ? 'measured' : 'inferred (bridged or extrapolated)'}
            </dd>
          </>
        ) : null}
        {row.measuredFrac !== null ? (
          <>
            <dt>Measured</dt>
            <dd
              data-testid="tooltip-measured"
              title="share of the track's points measured on the STmap; the rest were bridged through occlusions or extrapolated to the scanline's ends"
            >
              {Math.round(row.measuredFrac * 100)} % of points
            </dd>
          </>
        ) : null}
        {row.travelTime !== null ? (
          <>
            <dt>Travel time</dt>
            <dd data-testid="tooltip-travel">{formatSeconds(row.travelTime)}</dd>
          </>
        ) : null}
        <dt>Time</dt>
        <dd>
          {formatSeconds(row.tStart)} – {formatSeconds(row.tEnd)}
        </dd>
        <dt>Points</dt>
        <dd>{row.nPoints}</dd>
      </dl>
    </div>
  );
}
