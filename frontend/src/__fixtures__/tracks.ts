/** Small hand-made API responses for the unit tests (vitest only). */
import type {Job, Site, TrackCollection, TrackFeature} from '../api/types';

const LON0 = -74.4461;
const LAT0 = 40.4963;
/** metres → degrees near the fixture origin */
const DLAT = 1 / 111195;
const DLON = 1 / (111195 * Math.cos((LAT0 * Math.PI) / 180));

function feature(
  id: string,
  scanline: string,
  coords: [number, number][] | null,
  props: Partial<TrackFeature['properties']> = {},
): TrackFeature {
  const n = coords?.length ?? props.pixel_path?.length ?? 0;
  return {
    type: 'Feature',
    geometry: coords ? {type: 'LineString', coordinates: coords} : null,
    properties: {
      track_id: id,
      job_id: 'job-geo',
      scanline_id: scanline,
      movement: null,
      t_start: 10,
      t_end: 10 + (n - 1) * 0.5,
      n_points: n,
      mean_speed_mps: null,
      times: Array.from({length: n}, (_, i) => 10 + i * 0.5),
      speeds: null,
      pixel_path: null,
      ...props,
    },
  };
}

/** Two northbound tracks 5 m/s (18 km/h) and 10 m/s (36 km/h), lon/lat LineStrings. */
export const GEO_TRACKS: TrackCollection = {
  type: 'FeatureCollection',
  features: [
    feature(
      'a1',
      'NB-thru',
      [0, 1, 2, 3, 4].map((i) => [LON0, LAT0 + i * 2.5 * DLAT]),
      {mean_speed_mps: 5, speeds: [5, 5, 5, 5, 5], movement: 'northbound through'},
    ),
    feature(
      'b2',
      'EB-thru',
      [0, 1, 2].map((i) => [LON0 + i * 5 * DLON, LAT0 + 10 * DLAT]),
      {mean_speed_mps: 10, speeds: [10, 10, 10], times: [12, 12.5, 13], t_start: 12, t_end: 13},
    ),
  ],
};

/** Not georeferenced: geometry null, pixel paths (image y down), no speeds. */
export const PIXEL_TRACKS: TrackCollection = {
  type: 'FeatureCollection',
  features: [
    feature('p1', 'SB-left', null, {
      pixel_path: [
        [100, 50],
        [100, 150],
        [100, 250],
      ],
      times: [0, 1, 2],
      t_start: 0,
      t_end: 2,
      speeds: [],
    }),
    feature('p2', 'SB-left', null, {
      pixel_path: [
        [400, 300],
        [300, 300],
      ],
      times: [1, 3],
      t_start: 1,
      t_end: 3,
    }),
  ],
};

export const SITES: Site[] = [
  {id: 'empty', name: 'Empty', lon: null, lat: null, crs: null, cameras: [], job_count: 0},
  {
    id: 'route18',
    name: 'Route 18',
    lon: LON0,
    lat: LAT0,
    crs: 'EPSG:32618',
    cameras: [{id: 'c1', name: 'NE pole'}],
    job_count: 3,
  },
];

export function job(id: string, state: Job['state'], extra: Partial<Job> = {}): Job {
  return {
    id,
    video_id: `v-${id}`,
    site_id: 'route18',
    state,
    stage: null,
    progress: null,
    error: null,
    attempts: 1,
    created_at: '2026-12-13T08:00:00Z',
    started_at: null,
    finished_at: null,
    track_count: null,
    summary: null,
    ...extra,
  };
}
