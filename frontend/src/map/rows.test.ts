import {describe, expect, it} from 'vitest';
import {GEO_TRACKS, PIXEL_TRACKS} from '../__fixtures__/tracks';
import type {TrackCollection} from '../api/types';
import {
  collectionToTrackSet,
  decimateIndices,
  derivedSpeeds,
  euclid,
  haversineM,
  KMH,
  PXS,
  positionAt,
  timeExtent,
  vertexTimes,
} from './rows';

describe('GeoJSON → rows', () => {
  it('converts georeferenced LineStrings with API speeds to km/h rows', () => {
    const set = collectionToTrackSet(GEO_TRACKS);
    expect(set.mode).toBe('geo');
    expect(set.unit).toBe(KMH);
    expect(set.skipped).toBe(0);
    expect(set.rows).toHaveLength(2);
    const [a, b] = set.rows;
    expect(a?.id).toBe('a1');
    expect(a?.scanlineId).toBe('NB-thru');
    expect(a?.movement).toBe('northbound through');
    expect(a?.path).toHaveLength(5);
    expect(a?.path[0]).toEqual(GEO_TRACKS.features[0]?.geometry?.coordinates[0]);
    expect(a?.times).toEqual([10, 10.5, 11, 11.5, 12]);
    expect(a?.speeds.every((s) => Math.abs((s ?? 0) - 18) < 1e-9)).toBe(true);
    expect(a?.meanSpeed).toBeCloseTo(18);
    expect(b?.meanSpeed).toBeCloseTo(36);
    expect(b?.tStart).toBe(12);
    expect(b?.tEnd).toBe(13);
  });

  it('derives ground speeds when the API sent none', () => {
    const fc: TrackCollection = structuredClone(GEO_TRACKS);
    for (const f of fc.features) {
      f.properties.speeds = null;
      f.properties.mean_speed_mps = null;
    }
    const set = collectionToTrackSet(fc);
    expect(set.unit).toBe(KMH);
    // track a1 moves 2.5 m every 0.5 s = 5 m/s = 18 km/h
    for (const s of set.rows[0]?.speeds ?? []) expect(s).toBeCloseTo(18, 0);
    expect(set.rows[0]?.meanSpeed).toBeCloseTo(18, 0);
  });

  it('falls back to pixel paths (image y down) when geometry is null', () => {
    const set = collectionToTrackSet(PIXEL_TRACKS);
    expect(set.mode).toBe('pixel');
    expect(set.unit).toBe(PXS);
    expect(set.rows.map((r) => r.id)).toEqual(['p1', 'p2']);
    expect(set.rows[0]?.path).toEqual([
      [100, 50],
      [100, 150],
      [100, 250],
    ]);
    // 100 px per second down the image
    expect(set.rows[0]?.speeds).toEqual([100, 100, 100]);
    expect(set.rows[1]?.speeds).toEqual([50, 50]);
    expect(set.rows[1]?.meanSpeed).toBe(50);
  });

  it('keeps km/h in pixel mode when the API still sends m/s speeds', () => {
    const fc: TrackCollection = structuredClone(PIXEL_TRACKS);
    fc.features[0]!.properties.speeds = [2, 3, 4];
    const set = collectionToTrackSet(fc);
    expect(set.mode).toBe('pixel');
    expect(set.unit).toBe(KMH);
    expect(set.rows[0]?.speeds[1]).toBeCloseTo(10.8);
    // the track without speeds is drawn but has no km/h speed to show
    expect(set.rows[1]?.speeds).toEqual([null, null]);
    expect(set.rows[1]?.meanSpeed).toBeNull();
  });

  it('uses geo mode when any feature is georeferenced and skips the unusable ones', () => {
    const fc: TrackCollection = {
      type: 'FeatureCollection',
      features: [...GEO_TRACKS.features, ...PIXEL_TRACKS.features],
    };
    const set = collectionToTrackSet(fc);
    expect(set.mode).toBe('geo');
    expect(set.rows).toHaveLength(2);
    expect(set.skipped).toBe(2);
  });

  it('drops degenerate and malformed paths', () => {
    const fc = structuredClone(GEO_TRACKS);
    fc.features[0]!.geometry!.coordinates = [[1, 2]];
    fc.features[1]!.geometry!.coordinates = [
      [1, 2],
      [Number.NaN, 3],
    ];
    const set = collectionToTrackSet(fc);
    expect(set.rows).toHaveLength(0);
    expect(set.skipped).toBe(2);
    expect(collectionToTrackSet(null).rows).toEqual([]);
    expect(collectionToTrackSet({type: 'FeatureCollection', features: []}).mode).toBe('pixel');
  });

  it('repairs times that do not match the coordinates', () => {
    expect(vertexTimes([0, 1, 2], 3, 0, 2)).toEqual([0, 1, 2]);
    expect(vertexTimes([0, 1], 3, 4, 8)).toEqual([4, 6, 8]);
    expect(vertexTimes([0, 2, 1], 3, 0, 1)).toEqual([0, 0.5, 1]);
    expect(vertexTimes(null, 2, null, null)).toEqual([0, 1]);
  });
});

describe('kinematics helpers', () => {
  it('measures distances', () => {
    expect(haversineM([0, 0], [0, 1])).toBeCloseTo(111195, -1);
    expect(euclid([0, 0], [3, 4])).toBe(5);
  });

  it('derives per-vertex speeds with central differences', () => {
    const path: [number, number][] = [
      [0, 0],
      [10, 0],
      [30, 0],
    ];
    expect(derivedSpeeds(path, [0, 1, 2], euclid)).toEqual([10, 15, 20]);
    expect(derivedSpeeds(path, [0, 0, 0], euclid)).toEqual([null, null, null]);
    expect(derivedSpeeds([[0, 0]], [0], euclid)).toEqual([null]);
  });

  it('interpolates a row at a time', () => {
    const [row] = collectionToTrackSet(PIXEL_TRACKS).rows;
    expect(positionAt(row!, 0.5)?.position).toEqual([100, 100]);
    expect(positionAt(row!, 2)?.position).toEqual([100, 250]);
    expect(positionAt(row!, 2.5)).toBeNull();
    expect(positionAt(row!, -1)).toBeNull();
    expect(timeExtent(collectionToTrackSet(PIXEL_TRACKS).rows)).toEqual([0, 3]);
    expect(timeExtent([])).toEqual([0, 0]);
  });
});

describe('derived speed smoothing', () => {
  it('averages integer-pixel jitter over the window', () => {
    // 30 fps, 1 px every 3 frames = 10 px/s, but positions move in whole pixels
    const times = Array.from({length: 61}, (_, i) => i / 30);
    const path = times.map((_, i) => [Math.floor(i / 3), 0] as [number, number]);
    const raw = derivedSpeeds(path, times, euclid, 0);
    const smooth = derivedSpeeds(path, times, euclid, 0.5);
    const spread = (xs: (number | null)[]) => {
      const v = xs.slice(10, -10).map((x) => x ?? 0);
      return Math.max(...v) - Math.min(...v);
    };
    expect(spread(raw)).toBeGreaterThan(10);
    expect(spread(smooth)).toBeLessThan(5);
    for (const s of smooth.slice(10, -10)) expect(Math.abs((s ?? 0) - 10)).toBeLessThan(2.5);
  });
});

describe('vehicle summary', () => {
  it('carries the travel time between the scanline ends when the API has it', () => {
    const fc: TrackCollection = structuredClone(GEO_TRACKS);
    fc.features[0]!.properties.travel_time_s = 3.25;
    fc.features[1]!.properties.travel_time_s = null;
    const [a, b] = collectionToTrackSet(fc).rows;
    expect(a?.travelTime).toBe(3.25);
    expect(b?.travelTime).toBeNull();
  });
});

describe('measured and inferred vertices', () => {
  it('reads the per-vertex flags, their share and the flag at a time', () => {
    const fc: TrackCollection = structuredClone(GEO_TRACKS);
    fc.features[0]!.properties.measured = [false, true, true, true, false];
    const [a, b] = collectionToTrackSet(fc, {decimate: false}).rows;
    expect(a?.measured).toEqual([false, true, true, true, false]);
    expect(a?.measuredFrac).toBeCloseTo(0.6);
    // a segment is inferred when either end is: 10-10.5 s bridges into the first measurement
    expect(positionAt(a!, 10.25)?.measured).toBe(false);
    expect(positionAt(a!, 11.25)?.measured).toBe(true);
    expect(positionAt(a!, 11.75)?.measured).toBe(false);
    // no flags from the API (older jobs): unknown, not "measured"
    expect(b?.measured).toBeNull();
    expect(b?.measuredFrac).toBeNull();
    expect(positionAt(b!, 12.5)?.measured).toBeNull();
  });

  it('ignores flags that do not match the vertices', () => {
    const fc: TrackCollection = structuredClone(GEO_TRACKS);
    fc.features[0]!.properties.measured = [true, false];
    fc.features[1]!.properties.measured = [true, null, true];
    const [a, b] = collectionToTrackSet(fc).rows;
    expect(a?.measured).toBeNull();
    expect(b?.measured).toBeNull();
  });

  it('keeps both vertices around a change between measured and inferred when decimating', () => {
    const fc: TrackCollection = structuredClone(PIXEL_TRACKS);
    const p = fc.features[0]!.properties;
    const n = 100;
    p.pixel_path = Array.from({length: n}, (_, i) => [i * 0.5, 0] as [number, number]);
    p.times = Array.from({length: n}, (_, i) => i / 30);
    // measured except a bridge over samples 40-59
    p.measured = Array.from({length: n}, (_, i) => i < 40 || i >= 60);
    const row = collectionToTrackSet(fc).rows[0]!;
    expect(row.path.length).toBeLessThan(60);
    expect(row.measured).toHaveLength(row.path.length);
    expect(row.measuredFrac).toBeCloseTo(0.8);
    const at = (t: number) => row.times.indexOf(t);
    for (const i of [39, 40, 59, 60]) expect(at(i / 30)).toBeGreaterThanOrEqual(0);
    expect(row.measured![at(39 / 30)]).toBe(true);
    expect(row.measured![at(40 / 30)]).toBe(false);
    expect(row.measured![at(59 / 30)]).toBe(false);
    expect(row.measured![at(60 / 30)]).toBe(true);
    // every kept vertex carries its own flag
    row.times.forEach((t, k) => {
      const i = Math.round(t * 30);
      expect(row.measured![k]).toBe(i < 40 || i >= 60);
    });
  });
});

describe('decimation', () => {
  const opts = {minDist: 1, maxGap: 1, maxDv: 3};

  it('keeps ends, moves, gaps and speed changes', () => {
    // 0.25 units per step at 10 Hz, then a stop of 3 s, then a speed jump
    const path: [number, number][] = [];
    const times: number[] = [];
    const speeds: (number | null)[] = [];
    for (let i = 0; i <= 20; i++) {
      path.push([i * 0.25, 0]);
      times.push(i * 0.1);
      speeds.push(9);
    }
    for (let i = 1; i <= 30; i++) {
      path.push([5, 0]);
      times.push(2 + i * 0.1);
      speeds.push(0);
    }
    const keep = decimateIndices(path, times, speeds, euclid, opts);
    expect(keep[0]).toBe(0);
    expect(keep[keep.length - 1]).toBe(path.length - 1);
    expect(keep.length).toBeLessThan(path.length / 3);
    // every kept neighbour pair is within the gap in time (plus one sample of float slack)
    for (let k = 1; k < keep.length; k++) {
      expect(times[keep[k]!]! - times[keep[k - 1]!]!).toBeLessThanOrEqual(1.1 + 1e-9); // max gap plus one sample
    }
    // the stop (speed 9 → 0) is kept where it starts
    expect(keep).toContain(21);
  });

  it('leaves short paths alone and is applied by collectionToTrackSet', () => {
    expect(decimateIndices([[0, 0]], [0], [null], euclid, opts)).toEqual([0]);
    const fc: TrackCollection = structuredClone(PIXEL_TRACKS);
    const p = fc.features[0]!.properties;
    p.pixel_path = Array.from({length: 100}, (_, i) => [i * 0.5, 0] as [number, number]);
    p.times = Array.from({length: 100}, (_, i) => i / 30);
    const dense = collectionToTrackSet(fc, {decimate: false}).rows[0]!;
    const sparse = collectionToTrackSet(fc).rows[0]!;
    expect(dense.path).toHaveLength(100);
    expect(sparse.path.length).toBeLessThan(40);
    expect(sparse.nPoints).toBe(p.n_points);
    expect(sparse.tStart).toBe(dense.tStart);
    expect(sparse.tEnd).toBe(dense.tEnd);
    expect(sparse.meanSpeed).toBeCloseTo(dense.meanSpeed ?? 0);
  });
});
