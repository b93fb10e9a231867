import {
  type Domain,
  legendTicks,
  NO_SPEED_COLOR,
  type RGB,
  rampGradientCss,
  rgbCss,
} from '../map/colors';
import {type HeatMetric, TRAFFIC_RAMP} from '../map/heat';

export interface HeatLegend {
  metric: HeatMetric;
  domain: Domain;
  /** the cell size, e.g. "2 m" */
  cell: string;
}

export interface LegendProps {
  domain: Domain;
  unit: string;
  showUnknown: boolean;
  /** some trajectories have stretches that were not measured (drawn faded) */
  showInferred?: boolean;
  /** the heatmap shown under the trajectories, if any */
  heat?: HeatLegend | null;
}

function Ramp({domain, ramp}: {domain: Domain; ramp?: readonly RGB[]}) {
  const ticks = legendTicks(domain);
  const [lo, hi] = domain;
  return (
    <>
      <div className="legend__ramp" style={{background: rampGradientCss(ramp)}} />
      <div className="legend__ticks">
        {ticks.map((t, i) => (
          <span
            key={t}
            className="legend__tick"
            style={{left: `${((t - lo) / (hi - lo || 1)) * 100}%`}}
          >
            {i === ticks.length - 1 && t === hi ? `≥${t}` : t}
          </span>
        ))}
      </div>
    </>
  );
}

/** Speed ramp with ticks; the last tick is "≥ max" because faster vertices are clamped. */
export function Legend({domain, unit, showUnknown, showInferred = false, heat}: LegendProps) {
  return (
    <div className="legend overlay" data-testid="legend" data-overlay="">
      {heat ? (
        <div className="legend__heat" data-testid="heat-legend" data-metric={heat.metric}>
          <div className="legend__title">
            {heat.metric === 'speed' ? '85th-percentile speed' : 'Vehicles'}{' '}
            <span className="legend__unit">
              {heat.metric === 'speed' ? `${unit} · ` : ''}per {heat.cell} cell
            </span>
          </div>
          <Ramp domain={heat.domain} {...(heat.metric === 'traffic' ? {ramp: TRAFFIC_RAMP} : {})} />
        </div>
      ) : null}
      <div className="legend__title">
        Speed <span className="legend__unit">{unit}</span>
      </div>
      <Ramp domain={domain} />
      {showUnknown ? (
        <div className="legend__unknown">
          <span className="legend__swatch" style={{background: rgbCss(NO_SPEED_COLOR)}} />
          speed unknown
        </div>
      ) : null}
      {showInferred ? (
        <div
          className="legend__unknown"
          data-testid="legend-inferred"
          title="stretches bridged through an occlusion or extrapolated to a scanline end"
        >
          <span className="legend__swatch legend__swatch--inferred" />
          faded = inferred, not measured
        </div>
      ) : null}
    </div>
  );
}
