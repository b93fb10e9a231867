import {TripsLayer} from '@deck.gl/geo-layers';
import {LineLayer, PathLayer, ScatterplotLayer} from '@deck.gl/layers';
import {describe, expect, it} from 'vitest';
import {GEO_TRACKS, PIXEL_TRACKS} from '../../__fixtures__/tracks';
import {SPEED_RAMP} from '../colors';
import {makeGrid} from '../grid';
import {collectionToTrackSet, type TrackRow} from '../rows';
import {EXTENT_LAYER_ID, GRID_LAYER_ID, makeExtentLayer, makeGridLayer} from './reference';
import {GHOST_COLOR, INFERRED_ALPHA, makeTracksLayer, rowColors, TRACKS_LAYER_ID} from './tracks';
import {HEADS_LAYER_ID, headsAt, makeHeadsLayer, makeTripsLayer, TRIPS_LAYER_ID} from './trips';

const rows = collectionToTrackSet(GEO_TRACKS).rows;
const domain = [0, 36] as const;

type Accessor<T, R> = (d: T) => R;

describe('tracks layer', () => {
  it('is a pickable PathLayer with a stable id over the same data', () => {
    const a = makeTracksLayer(rows, {domain});
    const b = makeTracksLayer(rows, {domain: [0, 80], dimmed: true});
    expect(a).toBeInstanceOf(PathLayer);
    expect(a.id).toBe(TRACKS_LAYER_ID);
    expect(b.id).toBe(TRACKS_LAYER_ID);
    expect(a.props.data).toBe(rows);
    expect(a.props.pickable).toBe(true);
    expect(b.props.getColor).toEqual(GHOST_COLOR);
    expect(b.props.updateTriggers.getColor).toEqual([0, 80, true]);
  });

  it('colours each vertex by speed and re-evaluates colours when the domain changes', () => {
    const layer = makeTracksLayer(rows, {domain});
    const getColor = layer.props.getColor as unknown as Accessor<TrackRow, number[][]>;
    const slow = getColor(rows[0] as TrackRow);
    const fast = getColor(rows[1] as TrackRow);
    expect(slow).toHaveLength(rows[0]?.path.length ?? -1);
    expect(fast[0]).toEqual([...SPEED_RAMP[SPEED_RAMP.length - 1]!, 255]); // 36 km/h = domain max
    expect(slow[0]).not.toEqual(fast[0]);
    expect(layer.props.updateTriggers.getColor).toEqual([0, 36, false]);
    const getPath = layer.props.getPath as unknown as Accessor<TrackRow, unknown>;
    expect(getPath(rows[0] as TrackRow)).toBe(rows[0]?.path);
  });

  it('draws pixel-mode rows the same way', () => {
    const pix = collectionToTrackSet(PIXEL_TRACKS).rows;
    const colors = rowColors(pix[0] as TrackRow, [0, 100]);
    expect(colors).toEqual([
      [...SPEED_RAMP[SPEED_RAMP.length - 1]!, 255],
      [...SPEED_RAMP[SPEED_RAMP.length - 1]!, 255],
      [...SPEED_RAMP[SPEED_RAMP.length - 1]!, 255],
    ]);
  });
});

describe('inferred stretches', () => {
  const fc = structuredClone(GEO_TRACKS);
  fc.features[1]!.properties.measured = [true, true, false];
  const flagged = collectionToTrackSet(fc, {decimate: false}).rows;
  const faded = Math.round(255 * INFERRED_ALPHA);

  it('fades the vertices that were not measured, on the map and in the trails', () => {
    const colors = rowColors(flagged[1] as TrackRow, domain);
    expect(colors.map((c) => c[3])).toEqual([255, 255, faded]);
    // same hue: only the opacity tells inferred from measured
    expect(colors[2]?.slice(0, 3)).toEqual(colors[0]?.slice(0, 3));
    const trips = makeTripsLayer(flagged, {domain, currentTime: 12});
    const getColor = trips.props.getColor as unknown as Accessor<TrackRow, number[][]>;
    expect(getColor(flagged[1] as TrackRow).map((c) => c[3])).toEqual([255, 255, faded]);
    // no flags (older jobs): drawn as before
    expect(rowColors(flagged[0] as TrackRow, domain).every((c) => c[3] === 255)).toBe(true);
  });

  it('draws a faded head while the vehicle is inferred', () => {
    const at = (t: number) => headsAt(flagged, t).find((h) => h.row.id === 'b2')!;
    expect(at(12.25).measured).toBe(true);
    expect(at(12.75).measured).toBe(false);
    const layer = makeHeadsLayer([at(12.25), at(12.75)], {domain, currentTime: 12.75});
    const fill = layer.props.getFillColor as unknown as Accessor<unknown, number[]>;
    expect(fill(at(12.25))[3]).toBe(255);
    expect(fill(at(12.75))[3]).toBe(faded);
  });
});

describe('replay layers', () => {
  it('builds a TripsLayer on the seconds clock of properties.times', () => {
    const layer = makeTripsLayer(rows, {domain, currentTime: 11, trailLength: 4});
    expect(layer).toBeInstanceOf(TripsLayer);
    expect(layer.id).toBe(TRIPS_LAYER_ID);
    expect(layer.props.currentTime).toBe(11);
    expect(layer.props.trailLength).toBe(4);
    const getTimestamps = layer.props.getTimestamps as unknown as Accessor<TrackRow, number[]>;
    expect(getTimestamps(rows[0] as TrackRow)).toEqual([10, 10.5, 11, 11.5, 12]);
    expect(makeTripsLayer(rows, {domain, currentTime: 0, visible: false}).props.visible).toBe(
      false,
    );
  });

  it('puts a head on every vehicle alive at the current time', () => {
    expect(headsAt(rows, 11).map((h) => h.row.id)).toEqual(['a1']);
    expect(headsAt(rows, 12.5).map((h) => h.row.id)).toEqual(['b2']);
    expect(headsAt(rows, 99)).toEqual([]);
    const layer = makeHeadsLayer(headsAt(rows, 12), {domain, currentTime: 12});
    expect(layer).toBeInstanceOf(ScatterplotLayer);
    expect(layer.id).toBe(HEADS_LAYER_ID);
    expect(layer.props.data).toHaveLength(2);
  });
});

describe('reference layers', () => {
  it('draws the grid and the dashed extent', () => {
    const grid = makeGrid([0, 0, 100, 100], 'pixel');
    const g = makeGridLayer(grid.lines);
    expect(g).toBeInstanceOf(LineLayer);
    expect(g.id).toBe(GRID_LAYER_ID);
    expect(g.props.pickable).toBe(false);
    const e = makeExtentLayer([0, 0, 100, 100]);
    expect(e.id).toBe(EXTENT_LAYER_ID);
    expect(e.props.data).toHaveLength(1);
    expect(makeExtentLayer(null).props.data).toHaveLength(0);
  });
});
