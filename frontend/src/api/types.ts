/**
 * Types of the SIMT REST API (`/api/v1`), written by hand from docs/contracts.md.
 * Only what the portal reads is typed strictly; unknown extras are tolerated.
 */

export interface Camera {
  id: string;
  name: string;
}

export interface Site {
  id: string;
  name: string;
  lon: number | null;
  lat: number | null;
  crs: string | null;
  cameras: Camera[];
  job_count: number;
}

export type JobState = 'queued' | 'running' | 'succeeded' | 'failed';

export interface Job {
  id: string;
  video_id: string | null;
  site_id: string | null;
  camera_id?: string | null;
  state: JobState;
  stage: string | null;
  /** 0..1 */
  progress: number | null;
  error: string | null;
  attempts: number | null;
  created_at: string | null;
  started_at: string | null;
  finished_at: string | null;
  track_count: number | null;
  summary: Record<string, unknown> | null;
}

export interface Health {
  status: string;
  db: boolean;
  broker: boolean;
}

export interface TrackProperties {
  track_id: string;
  job_id: string;
  scanline_id: string;
  movement: string | null;
  t_start: number;
  t_end: number;
  n_points: number;
  mean_speed_mps: number | null;
  /** when the front reached the scanline's first / last point, and the time between (null: not
   * inside the clip, lost, or a job stored before migration 0003) */
  entry_time_s?: number | null;
  exit_time_s?: number | null;
  travel_time_s?: number | null;
  /** seconds, one per vertex */
  times: number[];
  /** m/s, one per vertex (may be empty or contain nulls when not georeferenced) */
  speeds: (number | null)[] | null;
  /**
   * per vertex: the front was measured on the STmap (false: bridged through an occlusion or
   * extrapolated to an end point; null or absent: not recorded, jobs stored before migration 0002)
   */
  measured?: (boolean | null)[] | null;
  /** image pixel coordinates [u, v], image y down */
  pixel_path: [number, number][] | null;
  /** per vertex: the front's distance along the scanline from its first point (pixels) */
  s_px?: (number | null)[] | null;
}

export interface LineString {
  type: 'LineString';
  coordinates: number[][];
}

export interface TrackFeature {
  type: 'Feature';
  id?: string | number;
  geometry: LineString | null;
  properties: TrackProperties;
}

export interface TrackCollection {
  type: 'FeatureCollection';
  features: TrackFeature[];
}

export const ACTIVE_STATES: readonly JobState[] = ['queued', 'running'];

export function isActive(job: Pick<Job, 'state'>): boolean {
  return ACTIVE_STATES.includes(job.state);
}

/** One cell of `GET /api/v1/heatmap` (the job's track points binned in squares). */
export interface HeatCellProperties {
  i: number;
  j: number;
  /** track points in the cell */
  samples: number;
  /** distinct vehicles (tracks) that drove through it */
  vehicles: number;
  /** vehicle-seconds spent in it (samples / fps; null when the frame rate is unknown) */
  dwell_s: number | null;
  mean_speed_mps: number | null;
  /** 85th-percentile speed of its points */
  p85_speed_mps: number | null;
  /** the cell in image pixels, for jobs that are not georeferenced (geometry is null then) */
  pixel_polygon?: [number, number][];
}

export interface HeatCellFeature {
  type: 'Feature';
  id?: string;
  geometry: {type: 'Polygon'; coordinates: [number, number][][]} | null;
  properties: HeatCellProperties;
}

export interface HeatmapCollection {
  type: 'FeatureCollection';
  job_id: string;
  mode: 'geo' | 'pixel';
  cell: number;
  cell_units: 'm' | 'px';
  fps: number | null;
  origin: [number, number] | null;
  features: HeatCellFeature[];
}
