import type {Job, Site} from '../api/types';
import {formatCoord, formatDuration, formatPercent, formatRelative, shortId} from '../format';
import type {Resource} from '../hooks/useResource';
import {Spinner} from './StateMessage';

export interface SidebarProps {
  sites: Resource<Site[]>;
  siteId: string | null;
  onSite: (id: string) => void;
  jobs: Resource<Job[]>;
  jobId: string | null;
  onJob: (id: string) => void;
}

const STATE_LABEL: Record<Job['state'], string> = {
  queued: 'Queued',
  running: 'Running',
  succeeded: 'Succeeded',
  failed: 'Failed',
};

export function StateBadge({state}: {state: Job['state']}) {
  return (
    <span className={`badge badge--${state}`} data-testid="job-state">
      {state === 'running' ? <span className="badge__pulse" aria-hidden="true" /> : null}
      {STATE_LABEL[state] ?? state}
    </span>
  );
}

export function ProgressBar({value, state}: {value: number | null; state: Job['state']}) {
  const indeterminate = state === 'queued' || value === null || !Number.isFinite(value);
  const pct = indeterminate ? 100 : Math.round(Math.min(1, Math.max(0, value ?? 0)) * 100);
  return (
    <div
      className={`progress${indeterminate ? ' progress--indeterminate' : ''}`}
      data-testid="job-progress"
      role="progressbar"
      aria-valuemin={0}
      aria-valuemax={100}
      aria-valuenow={indeterminate ? undefined : pct}
    >
      <div className="progress__bar" style={indeterminate ? undefined : {width: `${pct}%`}} />
    </div>
  );
}

function SiteList({sites, siteId, onSite}: Pick<SidebarProps, 'sites' | 'siteId' | 'onSite'>) {
  if (sites.loading) {
    return (
      <p className="panel__hint">
        <Spinner /> Loading sites…
      </p>
    );
  }
  if (sites.error && !sites.data) {
    return (
      <p className="panel__hint panel__hint--error" data-testid="sites-error">
        Sites unavailable: {sites.error.message}
      </p>
    );
  }
  const list = sites.data ?? [];
  if (list.length === 0) {
    return (
      <p className="panel__hint" data-testid="sites-empty">
        No sites yet. Create one with <code>POST /api/v1/sites</code>.
      </p>
    );
  }
  return (
    <ul className="list" data-testid="site-list">
      {list.map((site) => (
        <li key={site.id}>
          <button
            type="button"
            className={`site${site.id === siteId ? ' is-selected' : ''}`}
            data-testid="site-item"
            data-site-id={site.id}
            aria-pressed={site.id === siteId}
            onClick={() => onSite(site.id)}
          >
            <span className="site__row">
              <span className="site__name">{site.name || site.id}</span>
              <span className="site__count" title="jobs">
                {site.job_count} {site.job_count === 1 ? 'job' : 'jobs'}
              </span>
            </span>
            <span className="site__meta">
              <span>{formatCoord(site.lon, site.lat)}</span>
              {site.crs ? <span className="mono">{site.crs}</span> : null}
              <span>
                {site.cameras.length} {site.cameras.length === 1 ? 'camera' : 'cameras'}
              </span>
            </span>
          </button>
        </li>
      ))}
    </ul>
  );
}

function JobItem({
  job,
  selected,
  onJob,
  camera,
}: {
  job: Job;
  selected: boolean;
  onJob: (id: string) => void;
  camera: string | null;
}) {
  const active = job.state === 'queued' || job.state === 'running';
  return (
    <li>
      <button
        type="button"
        className={`job job--${job.state}${selected ? ' is-selected' : ''}`}
        data-testid="job-item"
        data-job-id={job.id}
        data-job-state={job.state}
        aria-pressed={selected}
        onClick={() => onJob(job.id)}
      >
        <span className="job__row">
          <span className="job__id mono" title={job.id}>
            {shortId(job.id)}
          </span>
          <StateBadge state={job.state} />
        </span>
        {active ? (
          <>
            <span className="job__row job__row--small">
              <span className="job__stage" data-testid="job-stage">
                {job.state === 'queued' ? 'waiting for a worker' : (job.stage ?? 'starting')}
              </span>
              <span className="mono">
                {job.state === 'running' ? formatPercent(job.progress) : ''}
              </span>
            </span>
            <ProgressBar value={job.progress} state={job.state} />
          </>
        ) : null}
        {job.state === 'failed' && job.error ? (
          <span className="job__error" title={job.error}>
            {job.error}
          </span>
        ) : null}
        <span className="job__meta">
          <span title={job.created_at ?? ''}>{formatRelative(job.created_at)}</span>
          {camera ? <span>{camera}</span> : null}
          {job.state === 'succeeded' ? (
            <>
              <span>{job.track_count ?? 0} tracks</span>
              <span>{formatDuration(job.started_at, job.finished_at)}</span>
            </>
          ) : null}
          {job.stage && !active && job.state !== 'succeeded' ? (
            <span>stage {job.stage}</span>
          ) : null}
        </span>
      </button>
    </li>
  );
}

function JobList({
  jobs,
  jobId,
  onJob,
  siteId,
  cameras,
}: Pick<SidebarProps, 'jobs' | 'jobId' | 'onJob' | 'siteId'> & {cameras: Map<string, string>}) {
  if (!siteId) return null;
  if (jobs.loading) {
    return (
      <p className="panel__hint">
        <Spinner /> Loading jobs…
      </p>
    );
  }
  if (jobs.error && !jobs.data) {
    return (
      <p className="panel__hint panel__hint--error" data-testid="jobs-error">
        Jobs unavailable: {jobs.error.message}
      </p>
    );
  }
  const list = jobs.data ?? [];
  if (list.length === 0) {
    return (
      <p className="panel__hint" data-testid="jobs-empty">
        No jobs for this site. Upload a video with <code>POST /api/v1/videos</code> or record a
        stream with <code>POST /api/v1/streams</code>.
      </p>
    );
  }
  return (
    <ul className="list" data-testid="job-list">
      {list.map((job) => (
        <JobItem
          key={job.id}
          job={job}
          selected={job.id === jobId}
          onJob={onJob}
          camera={job.camera_id ? (cameras.get(job.camera_id) ?? null) : null}
        />
      ))}
    </ul>
  );
}

export function Sidebar(props: SidebarProps) {
  const site = props.sites.data?.find((s) => s.id === props.siteId);
  const cameras = new Map((site?.cameras ?? []).map((c) => [c.id, c.name]));
  const activeCount =
    props.jobs.data?.filter((j) => j.state === 'queued' || j.state === 'running').length ?? 0;
  return (
    <aside className="sidebar" data-testid="sidebar">
      <section className="panel">
        <h2 className="panel__title">
          Sites
          {props.sites.data ? (
            <span className="panel__count">{props.sites.data.length}</span>
          ) : null}
        </h2>
        <SiteList sites={props.sites} siteId={props.siteId} onSite={props.onSite} />
      </section>
      <section className="panel panel--grow">
        <h2 className="panel__title">
          Jobs
          {props.jobs.data ? <span className="panel__count">{props.jobs.data.length}</span> : null}
          {activeCount > 0 ? (
            <span className="panel__live" title="refreshing every 1.5 s">
              <span className="badge__pulse" aria-hidden="true" /> live
            </span>
          ) : null}
        </h2>
        <JobList
          jobs={props.jobs}
          jobId={props.jobId}
          onJob={props.onJob}
          siteId={props.siteId}
          cameras={cameras}
        />
      </section>
    </aside>
  );
}
