import {PathStyleExtension, type PathStyleExtensionProps} from '@deck.gl/extensions';
import {LineLayer, PathLayer} from '@deck.gl/layers';
import type {Bounds} from '../bounds';
import {boundsRing, type GridLine} from '../grid';
import type {Position2} from '../rows';

export const GRID_LAYER_ID = 'grid';
export const EXTENT_LAYER_ID = 'extent';
export const FRAME_LAYER_ID = 'frame';

export const GRID_MINOR: [number, number, number, number] = [120, 140, 165, 34];
export const GRID_MAJOR: [number, number, number, number] = [120, 140, 165, 70];
export const EXTENT_COLOR: [number, number, number, number] = [150, 170, 195, 150];
export const FRAME_COLOR: [number, number, number, number] = [150, 170, 195, 90];

/** The reference grid that replaces basemap tiles. */
export function makeGridLayer(lines: readonly GridLine[]) {
  return new LineLayer<GridLine>({
    id: GRID_LAYER_ID,
    data: lines as GridLine[],
    getSourcePosition: (l) => l.source,
    getTargetPosition: (l) => l.target,
    getColor: (l) => (l.major ? GRID_MAJOR : GRID_MINOR),
    getWidth: 1,
    widthUnits: 'pixels',
    pickable: false,
  });
}

/** Dashed outline of the tracks' extent. */
export function makeExtentLayer(bounds: Bounds | null) {
  const data: {path: Position2[]}[] = bounds ? [{path: boundsRing(bounds)}] : [];
  return new PathLayer<{path: Position2[]}, PathStyleExtensionProps<{path: Position2[]}>>({
    id: EXTENT_LAYER_ID,
    data,
    getPath: (d) => d.path,
    getColor: EXTENT_COLOR,
    getWidth: 1,
    widthUnits: 'pixels',
    getDashArray: [6, 5],
    dashJustified: true,
    extensions: [new PathStyleExtension({dash: true})],
    pickable: false,
  });
}

/** Outline of the video frame (pixel mode): image pixels 0..width × 0..height, y down. */
export function makeFrameLayer(size: [number, number] | null) {
  const data: {path: Position2[]}[] = size ? [{path: boundsRing([0, 0, size[0], size[1]])}] : [];
  return new PathLayer<{path: Position2[]}>({
    id: FRAME_LAYER_ID,
    data,
    getPath: (d) => d.path,
    getColor: FRAME_COLOR,
    getWidth: 1.5,
    widthUnits: 'pixels',
    pickable: false,
  });
}
