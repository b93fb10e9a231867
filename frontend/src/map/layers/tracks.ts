import {PathLayer} from '@deck.gl/layers';
import {type Domain, type RGBA, speedColor} from '../colors';
import type {TrackRow} from '../rows';

export const TRACKS_LAYER_ID = 'tracks';

/**
 * 2D map: draw in layer order, no depth test. A module constant, because deck.gl compares
 * object props by reference and a fresh literal on every render would force a redraw.
 */
export const NO_DEPTH_TEST = {depthCompare: 'always'} as const;

/** Colour of the full trajectories behind the replay trails. */
export const GHOST_COLOR: RGBA = [125, 140, 160, 38];

export interface TracksLayerOptions {
  domain: Domain;
  /** dim the full trajectories while the replay is showing trails */
  dimmed?: boolean;
  /** screen-pixel line width */
  width?: number;
}

/** Opacity of the inferred stretches (bridged or extrapolated) relative to the measured ones. */
export const INFERRED_ALPHA = 0.35;

/**
 * Per-vertex colours of a row in a speed domain (the PathLayer accepts Color[] per path); the
 * vertices that were not measured on the STmap (bridged, extrapolated) are faded.
 */
export function rowColors(row: TrackRow, domain: Domain, alpha = 255): RGBA[] {
  const m = row.measured;
  return row.speeds.map((s, i) =>
    speedColor(s, domain, m && m[i] === false ? Math.round(alpha * INFERRED_ALPHA) : alpha),
  );
}

/** All trajectories, coloured per vertex by speed. Pickable for the tooltip. */
export function makeTracksLayer(
  rows: readonly TrackRow[],
  {domain, dimmed = false, width = 2.5}: TracksLayerOptions,
) {
  return new PathLayer<TrackRow>({
    id: TRACKS_LAYER_ID,
    data: rows as TrackRow[],
    getPath: (r) => r.path,
    // While the replay shows trails, the full trajectories become grey ghosts (colour would pile
    // up where many tracks overlap and drown the trails).
    getColor: dimmed ? GHOST_COLOR : (r) => rowColors(r, domain),
    getWidth: width,
    widthUnits: 'pixels',
    widthMinPixels: 1,
    capRounded: true,
    jointRounded: true,
    opacity: 0.92,
    pickable: true,
    autoHighlight: true,
    highlightColor: [255, 255, 255, 230],
    parameters: NO_DEPTH_TEST,
    updateTriggers: {getColor: [domain[0], domain[1], dimmed]},
  });
}
