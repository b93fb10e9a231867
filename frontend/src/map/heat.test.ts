import {describe, expect, it} from 'vitest';
import type {HeatmapCollection} from '../api/types';
import {SPEED_RAMP} from './colors';
import {hasSpeeds, heatCells, heatColor, heatDomain, TRAFFIC_RAMP} from './heat';

function fc(mode: 'geo' | 'pixel'): HeatmapCollection {
  const cell = (i: number, vehicles: number, p85: number | null) => {
    const ring: [number, number][] = [
      [i, 0],
      [i + 1, 0],
      [i + 1, 1],
      [i, 1],
      [i, 0],
    ];
    return {
      type: 'Feature' as const,
      id: `${i},0`,
      geometry: mode === 'geo' ? {type: 'Polygon' as const, coordinates: [ring]} : null,
      properties: {
        i,
        j: 0,
        samples: 10 * vehicles,
        vehicles,
        dwell_s: vehicles / 3,
        mean_speed_mps: p85 === null ? null : p85 * 0.8,
        p85_speed_mps: p85,
        ...(mode === 'pixel' ? {pixel_polygon: ring} : {}),
      },
    };
  };
  return {
    type: 'FeatureCollection',
    job_id: 'j',
    mode,
    cell: 2,
    cell_units: mode === 'geo' ? 'm' : 'px',
    fps: 30,
    origin: [0, 0],
    features:
      mode === 'geo'
        ? [cell(0, 1, 5), cell(1, 12, 10), cell(2, 3, null)]
        : [cell(0, 2, null), cell(1, 4, null)],
  };
}

describe('heat cells', () => {
  it('take the polygon from the geometry, or from pixel_polygon without one', () => {
    const geo = heatCells(fc('geo'));
    expect(geo).toHaveLength(3);
    expect(geo[1]?.polygon[2]).toEqual([2, 1]);
    expect(geo[1]?.p85).toBeCloseTo(36); // 10 m/s in km/h
    expect(geo[2]?.p85).toBeNull();
    expect(hasSpeeds(geo)).toBe(true);
    const px = heatCells(fc('pixel'));
    expect(px.map((c) => c.polygon[1])).toEqual([
      [1, 0],
      [2, 0],
    ]);
    expect(hasSpeeds(px)).toBe(false);
  });

  it('colour traffic from few to many vehicles, speeds on the tracks ramp', () => {
    const cells = heatCells(fc('geo'));
    const traffic = heatDomain(cells, 'traffic');
    expect(traffic[0]).toBe(0);
    expect(traffic[1]).toBeGreaterThanOrEqual(12);
    const busiest = heatColor(cells[1] as never, 'traffic', [0, 12]);
    expect(busiest.slice(0, 3)).toEqual(TRAFFIC_RAMP[TRAFFIC_RAMP.length - 1]);
    expect(heatColor(cells[0] as never, 'traffic', [0, 12])[3]).toBe(215);
    // at least 5 vehicles, so that a single car is not painted as busy
    expect(heatDomain(heatCells(fc('pixel')), 'traffic')[1]).toBeGreaterThanOrEqual(5);
    const speed = heatDomain(cells, 'speed');
    expect(speed).toEqual([0, 40]); // 36 km/h rounded up to a legend maximum
    expect(heatColor(cells[1] as never, 'speed', [0, 36]).slice(0, 3)).toEqual(
      SPEED_RAMP[SPEED_RAMP.length - 1],
    );
  });
});
