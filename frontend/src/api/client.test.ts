import {describe, expect, it} from 'vitest';
import {GEO_TRACKS} from '../__fixtures__/tracks';
import {ApiClient, ApiError, type Fetch} from './client';
import {isActive} from './types';

function fakeFetch(status: number, body: unknown, seen: string[] = []): Fetch {
  return async (input) => {
    seen.push(String(input));
    return new Response(typeof body === 'string' ? body : JSON.stringify(body), {status});
  };
}

describe('ApiClient', () => {
  it('builds /api/v1 URLs with encoded query parameters', () => {
    const api = new ApiClient({baseUrl: 'http://h:8000/'});
    expect(api.url('/jobs', {site: 'a b', state: undefined})).toBe(
      'http://h:8000/api/v1/jobs?site=a+b',
    );
    expect(new ApiClient().url('/sites')).toBe('/api/v1/sites');
  });

  it('repeats a list parameter (the heatmap of some scanlines)', async () => {
    const seen: string[] = [];
    const api = new ApiClient({fetch: fakeFetch(200, {features: []}, seen)});
    await api.heatmap('j', undefined, 5, ['NB-T1', 'SB L1']);
    await api.heatmap('j');
    expect(seen).toEqual([
      '/api/v1/heatmap?job=j&cell=5&scanline=NB-T1&scanline=SB+L1',
      '/api/v1/heatmap?job=j',
    ]);
  });

  it('requests the contract paths and returns the parsed body', async () => {
    const seen: string[] = [];
    const api = new ApiClient({fetch: fakeFetch(200, GEO_TRACKS, seen)});
    const fc = await api.tracks('job/1');
    expect(fc.features).toHaveLength(2);
    await api.jobs('site-1');
    await api.job('j 1');
    await api.sites();
    await api.health();
    expect(seen).toEqual([
      '/api/v1/tracks?job=job%2F1',
      '/api/v1/jobs?site=site-1',
      '/api/v1/jobs/j%201',
      '/api/v1/sites',
      '/api/v1/health',
    ]);
  });

  it('raises ApiError with the FastAPI detail on HTTP errors', async () => {
    const api = new ApiClient({fetch: fakeFetch(404, {detail: 'Job not found'})});
    await expect(api.job('x')).rejects.toMatchObject({status: 404, message: '404 Job not found'});
    const bad = new ApiClient({fetch: fakeFetch(500, 'Internal Server Error')});
    await expect(bad.sites()).rejects.toBeInstanceOf(ApiError);
  });

  it('marks network failures as unreachable', async () => {
    const api = new ApiClient({
      fetch: async () => {
        throw new TypeError('Failed to fetch');
      },
    });
    const err = await api.sites().catch((e: unknown) => e);
    expect(err).toBeInstanceOf(ApiError);
    expect((err as ApiError).unreachable).toBe(true);
  });

  it('knows which job states are active', () => {
    expect(isActive({state: 'queued'})).toBe(true);
    expect(isActive({state: 'running'})).toBe(true);
    expect(isActive({state: 'failed'})).toBe(false);
  });
});
