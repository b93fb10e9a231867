import {TripsLayer} from '@deck.gl/geo-layers';
import {ScatterplotLayer} from '@deck.gl/layers';
import {type Domain, type RGBA, speedColor} from '../colors';
import {type Position2, positionAt, type TrackRow} from '../rows';
import {INFERRED_ALPHA, NO_DEPTH_TEST, rowColors} from './tracks';

export const TRIPS_LAYER_ID = 'trips';
export const HEADS_LAYER_ID = 'heads';
const HEAD_OUTLINE: RGBA = [12, 16, 22, 255];

export interface TripsLayerOptions {
  domain: Domain;
  /** seconds, same clock as properties.times */
  currentTime: number;
  /** seconds of trail behind each vehicle */
  trailLength?: number;
  visible?: boolean;
}

/** Animated trails of the trajectories up to `currentTime` (TripsLayer, times in seconds). */
export function makeTripsLayer(
  rows: readonly TrackRow[],
  {domain, currentTime, trailLength = 6, visible = true}: TripsLayerOptions,
) {
  return new TripsLayer<TrackRow>({
    id: TRIPS_LAYER_ID,
    data: rows as TrackRow[],
    getPath: (r) => r.path,
    getTimestamps: (r) => r.times,
    getColor: (r) => rowColors(r, domain),
    getWidth: 4.5,
    widthUnits: 'pixels',
    widthMinPixels: 2,
    capRounded: true,
    jointRounded: true,
    fadeTrail: true,
    trailLength,
    currentTime,
    visible,
    parameters: NO_DEPTH_TEST,
    updateTriggers: {getColor: [domain[0], domain[1]]},
  });
}

export interface Head {
  row: TrackRow;
  position: Position2;
  speed: number | null;
  /** the position is measured on the STmap (false: bridged or extrapolated; null: unknown) */
  measured: boolean | null;
}

/** Where each vehicle is at time t (only rows alive at t). */
export function headsAt(rows: readonly TrackRow[], t: number): Head[] {
  const heads: Head[] = [];
  for (const row of rows) {
    const at = positionAt(row, t);
    if (at) heads.push({row, position: at.position, speed: at.speed, measured: at.measured});
  }
  return heads;
}

/**
 * A dot at the head of every trail, in the vehicle's current speed colour; hollow (a faded fill)
 * while the head is inferred, not measured.
 */
export function makeHeadsLayer(
  heads: readonly Head[],
  {domain, visible = true}: TripsLayerOptions,
) {
  return new ScatterplotLayer<Head>({
    id: HEADS_LAYER_ID,
    data: heads as Head[],
    getPosition: (h) => h.position,
    getFillColor: (h): RGBA =>
      speedColor(h.speed, domain, h.measured === false ? Math.round(255 * INFERRED_ALPHA) : 255),
    getLineColor: HEAD_OUTLINE,
    getRadius: 4.5,
    radiusUnits: 'pixels',
    stroked: true,
    lineWidthUnits: 'pixels',
    getLineWidth: 1.5,
    pickable: true,
    visible,
    parameters: NO_DEPTH_TEST,
    updateTriggers: {getFillColor: [domain[0], domain[1]]},
  });
}
