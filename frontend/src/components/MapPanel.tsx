import {useEffect, useMemo} from 'react';
import {api} from '../api/client';
import type {Job, Site, TrackCollection} from '../api/types';
import {formatPercent, shortId} from '../format';
import {type Resource, useResource} from '../hooks/useResource';
import {collectionToTrackSet} from '../map/rows';
import {TrackMap} from '../map/TrackMap';
import {ProgressBar, StateBadge} from './Sidebar';
import {Spinner, StateMessage} from './StateMessage';

export interface MapPanelProps {
  sites: Resource<Site[]>;
  site: Site | null;
  jobs: Resource<Job[]>;
  job: Job | null;
}

function ReadyZero({jobId}: {jobId: string}) {
  useEffect(() => {
    window.__SIMT_READY__ = {tracks: 0, job: jobId, mode: 'geo'};
    return () => {
      window.__SIMT_READY__ = undefined;
    };
  }, [jobId]);
  return null;
}

function Tracks({job}: {job: Job}) {
  // Keyed by the finish time too, so a re-run of the same job id reloads its tracks.
  const key = `${job.id}@${job.finished_at ?? ''}`;
  const tracks = useResource<TrackCollection>(key, (signal) => api.tracks(job.id, signal));
  const set = useMemo(
    () => (tracks.data ? collectionToTrackSet(tracks.data) : null),
    [tracks.data],
  );

  if (tracks.error) {
    return (
      <StateMessage
        testId="state-tracks-error"
        tone="error"
        title="Could not load the tracks"
        action={{label: 'Retry', onClick: tracks.reload}}
      >
        <p>{tracks.error.message}</p>
      </StateMessage>
    );
  }
  if (!set) {
    return (
      <StateMessage testId="state-loading" tone="info" title="Loading tracks…" icon={<Spinner />}>
        <p>
          Job <span className="mono">{shortId(job.id)}</span>
          {job.track_count !== null ? ` · ${job.track_count} tracks` : ''}
        </p>
      </StateMessage>
    );
  }
  if (set.rows.length === 0) {
    return (
      <StateMessage testId="state-no-tracks" title="This job produced no tracks">
        <ReadyZero jobId={job.id} />
        <p>
          The video was processed, but no vehicle crossed a scanline
          {set.skipped ? ` (${set.skipped} tracks had no usable geometry)` : ''}.
        </p>
      </StateMessage>
    );
  }
  return <TrackMap key={key} set={set} job={job} />;
}

/** The map area: the selected job's trajectories, or a clear state saying why there are none. */
export function MapPanel({sites, site, jobs, job}: MapPanelProps) {
  let content: React.ReactNode;
  if (sites.error && !sites.data) {
    content = (
      <StateMessage
        testId="state-api-error"
        tone="error"
        title="Cannot reach the SIMT API"
        action={{label: 'Retry now', onClick: sites.reload}}
      >
        <p>{sites.error.message}</p>
        <p className="muted">Retrying every few seconds. Is the API running on this host?</p>
      </StateMessage>
    );
  } else if (sites.loading || (site && jobs.loading)) {
    content = (
      <StateMessage testId="state-loading" tone="info" title="Loading…" icon={<Spinner />} />
    );
  } else if (!site) {
    content = (
      <StateMessage testId="state-no-sites" title="No sites yet">
        <p>
          Create a site with <code>POST /api/v1/sites</code>, then upload a video to it.
        </p>
      </StateMessage>
    );
  } else if (jobs.error && !jobs.data) {
    content = (
      <StateMessage
        testId="state-jobs-error"
        tone="error"
        title="Could not load the jobs"
        action={{label: 'Retry', onClick: jobs.reload}}
      >
        <p>{jobs.error.message}</p>
      </StateMessage>
    );
  } else if (!job) {
    content = (
      <StateMessage testId="state-no-jobs" title={`No jobs for ${site.name || site.id}`}>
        <p>
          Upload a video with <code>POST /api/v1/videos</code> (multipart <code>file</code>,{' '}
          <code>site_id</code>, <code>scanlines</code>), or record a live stream with{' '}
          <code>POST /api/v1/streams</code> (<code>url</code>, <code>duration_s</code>). Its job
          will appear here.
        </p>
      </StateMessage>
    );
  } else if (job.state === 'failed') {
    content = (
      <StateMessage testId="state-job-failed" tone="error" title="This job failed">
        <p>
          Job <span className="mono">{shortId(job.id)}</span>
          {job.stage ? ` stopped during ${job.stage}` : ''}
          {job.attempts ? ` after ${job.attempts} attempt${job.attempts === 1 ? '' : 's'}` : ''}.
        </p>
        <pre className="state__error" data-testid="job-error">
          {job.error || 'No error message was recorded.'}
        </pre>
      </StateMessage>
    );
  } else if (job.state === 'queued' || job.state === 'running') {
    content = (
      <StateMessage
        testId="state-job-active"
        tone="info"
        title="Processing video…"
        icon={<Spinner />}
      >
        <p>
          Job <span className="mono">{shortId(job.id)}</span> <StateBadge state={job.state} />
        </p>
        <p className="muted">
          {job.state === 'queued'
            ? 'Waiting for a worker.'
            : `${job.stage ?? 'starting'} · ${formatPercent(job.progress)}`}
        </p>
        <ProgressBar value={job.progress} state={job.state} />
      </StateMessage>
    );
  } else {
    content = <Tracks key={job.id} job={job} />;
  }
  return (
    <main className="mapwrap" data-testid="map-panel">
      {content}
    </main>
  );
}
