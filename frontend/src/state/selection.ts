/** Pure selection rules for the side panel (unit tested). */
import type {Job, Site} from '../api/types';

/** The site to show: the requested one if it exists, else the first with jobs, else the first. */
export function pickSite(sites: readonly Site[], requested: string | null): string | null {
  if (requested && sites.some((s) => s.id === requested)) return requested;
  return (sites.find((s) => s.job_count > 0) ?? sites[0])?.id ?? null;
}

/**
 * The job to show. A job the user picked (or asked for in the URL) sticks while it exists.
 * Otherwise the newest succeeded job (the list is newest first), else the newest job of any
 * state, so a running or failed job still explains itself on the map.
 */
export function pickJob(
  jobs: readonly Job[],
  current: string | null,
  pinned: boolean,
): string | null {
  if (current && pinned && jobs.some((j) => j.id === current)) return current;
  const newestSucceeded = jobs.find((j) => j.state === 'succeeded');
  return (newestSucceeded ?? jobs[0])?.id ?? null;
}

/** Poll interval for the job list: fast while anything is queued or running. */
export function jobsPollMs(jobs: readonly Job[] | undefined, error: Error | null): number {
  if (error) return 4000;
  return jobs?.some((j) => j.state === 'queued' || j.state === 'running') ? 1500 : 10000;
}

export function readUrlSelection(search: string): {site: string | null; job: string | null} {
  const params = new URLSearchParams(search);
  return {site: params.get('site'), job: params.get('job')};
}

export function writeUrlSelection(search: string, site: string | null, job: string | null): string {
  const params = new URLSearchParams(search);
  if (site) params.set('site', site);
  else params.delete('site');
  if (job) params.set('job', job);
  else params.delete('job');
  const qs = params.toString();
  return qs ? `?${qs}` : '';
}
