import {type Domain, legendTicks, NO_SPEED_COLOR, rampGradientCss, rgbCss} from '../map/colors';

export interface LegendProps {
  domain: Domain;
  unit: string;
  showUnknown: boolean;
  /** some trajectories have stretches that were not measured (drawn faded) */
  showInferred?: boolean;
}

/** Speed ramp with ticks; the last tick is "≥ max" because faster vertices are clamped. */
export function Legend({domain, unit, showUnknown, showInferred = false}: LegendProps) {
  const ticks = legendTicks(domain);
  const [lo, hi] = domain;
  return (
    <div className="legend overlay" data-testid="legend" data-overlay="">
      <div className="legend__title">
        Speed <span className="legend__unit">{unit}</span>
      </div>
      <div className="legend__ramp" style={{background: rampGradientCss()}} />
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
