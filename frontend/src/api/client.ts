import type {Health, HeatmapCollection, Job, Site, TrackCollection} from './types';

/** Raised for any failed request; `status` is 0 when the API could not be reached at all. */
export class ApiError extends Error {
  readonly status: number;
  readonly url: string;

  constructor(message: string, status: number, url: string) {
    super(message);
    this.name = 'ApiError';
    this.status = status;
    this.url = url;
  }

  get unreachable(): boolean {
    return this.status === 0;
  }
}

export type Fetch = typeof fetch;

/** Query parameters; a list repeats its parameter. */
export type Query = Record<string, string | number | readonly (string | number)[] | undefined>;

export interface ApiClientOptions {
  /** Prefix of every path; the portal is served by the API itself, so '' by default. */
  baseUrl?: string;
  fetch?: Fetch;
}

function detailOf(body: unknown): string | null {
  if (body && typeof body === 'object' && 'detail' in body) {
    const detail = (body as {detail: unknown}).detail;
    if (typeof detail === 'string') return detail;
    return JSON.stringify(detail);
  }
  return null;
}

/** A small typed client over the endpoints the portal uses. */
export class ApiClient {
  private readonly baseUrl: string;
  private readonly fetchImpl: Fetch;

  constructor({baseUrl = '', fetch: fetchImpl}: ApiClientOptions = {}) {
    this.baseUrl = baseUrl.replace(/\/$/, '');
    this.fetchImpl = fetchImpl ?? ((input, init) => globalThis.fetch(input, init));
  }

  url(path: string, query: Query = {}): string {
    const params = new URLSearchParams();
    for (const [key, value] of Object.entries(query)) {
      // a list repeats the parameter (FastAPI's list queries)
      if (Array.isArray(value)) for (const v of value) params.append(key, String(v));
      else if (value !== undefined && value !== '') params.set(key, String(value));
    }
    const qs = params.toString();
    return `${this.baseUrl}/api/v1${path}${qs ? `?${qs}` : ''}`;
  }

  async get<T>(path: string, query?: Query, signal?: AbortSignal): Promise<T> {
    const url = this.url(path, query);
    let response: Response;
    try {
      response = await this.fetchImpl(url, {headers: {Accept: 'application/json'}, signal});
    } catch (err) {
      if (err instanceof DOMException && err.name === 'AbortError') throw err;
      throw new ApiError('The SIMT API cannot be reached.', 0, url);
    }
    let body: unknown = null;
    const text = await response.text();
    if (text) {
      try {
        body = JSON.parse(text);
      } catch {
        if (response.ok) throw new ApiError(`Invalid JSON from ${path}`, response.status, url);
      }
    }
    if (!response.ok) {
      const detail = detailOf(body) ?? (response.statusText || 'request failed');
      throw new ApiError(`${response.status} ${detail}`, response.status, url);
    }
    return body as T;
  }

  health(signal?: AbortSignal): Promise<Health> {
    return this.get<Health>('/health', undefined, signal);
  }

  sites(signal?: AbortSignal): Promise<Site[]> {
    return this.get<Site[]>('/sites', undefined, signal);
  }

  jobs(siteId: string, signal?: AbortSignal): Promise<Job[]> {
    return this.get<Job[]>('/jobs', {site: siteId}, signal);
  }

  job(jobId: string, signal?: AbortSignal): Promise<Job> {
    return this.get<Job>(`/jobs/${encodeURIComponent(jobId)}`, undefined, signal);
  }

  tracks(jobId: string, signal?: AbortSignal): Promise<TrackCollection> {
    return this.get<TrackCollection>('/tracks', {job: jobId}, signal);
  }

  /**
   * The job's points binned in square cells (default cell: 2 m, or 8 px without geometry),
   * optionally of some scanlines only.
   */
  heatmap(
    jobId: string,
    signal?: AbortSignal,
    cell?: number,
    scanlines?: readonly string[],
  ): Promise<HeatmapCollection> {
    return this.get<HeatmapCollection>(
      '/heatmap',
      {job: jobId, cell, ...(scanlines ? {scanline: scanlines} : {})},
      signal,
    );
  }
}

export const api = new ApiClient();
