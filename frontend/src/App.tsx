import {useCallback, useEffect, useMemo, useState} from 'react';
import {api} from './api/client';
import type {Job, Site} from './api/types';
import {Header} from './components/Header';
import {MapPanel} from './components/MapPanel';
import {Sidebar} from './components/Sidebar';
import {useResource} from './hooks/useResource';
import {
  jobsPollMs,
  pickJob,
  pickSite,
  readUrlSelection,
  writeUrlSelection,
} from './state/selection';

export function App() {
  const initial = useMemo(() => readUrlSelection(window.location.search), []);
  const [requestedSite, setRequestedSite] = useState<string | null>(initial.site);
  const [requestedJob, setRequestedJob] = useState<string | null>(initial.job);
  // A job the user clicked (or the URL named) stays selected; otherwise follow the newest result.
  const [pinned, setPinned] = useState(initial.job !== null);

  const sites = useResource<Site[]>('sites', (signal) => api.sites(signal), {
    pollMs: (_d, err) => (err ? 4000 : 15000),
  });
  const siteId = useMemo(
    () => (sites.data ? pickSite(sites.data, requestedSite) : null),
    [sites.data, requestedSite],
  );
  const jobs = useResource<Job[]>(siteId, (signal) => api.jobs(siteId ?? '', signal), {
    pollMs: jobsPollMs,
  });
  const jobId = useMemo(
    () => (jobs.data ? pickJob(jobs.data, requestedJob, pinned) : null),
    [jobs.data, requestedJob, pinned],
  );

  const site = sites.data?.find((s) => s.id === siteId) ?? null;
  const job = jobs.data?.find((j) => j.id === jobId) ?? null;

  useEffect(() => {
    if (!siteId) return;
    const search = writeUrlSelection(window.location.search, siteId, pinned ? jobId : null);
    if (search !== window.location.search) {
      window.history.replaceState(null, '', `${window.location.pathname}${search}`);
    }
  }, [siteId, jobId, pinned]);

  useEffect(() => {
    document.title = site
      ? `${site.name || site.id} · SIMT`
      : 'SIMT · Smart Intersection Mobility Testbed';
  }, [site]);

  const onSite = useCallback((id: string) => {
    setRequestedSite(id);
    setRequestedJob(null);
    setPinned(false);
  }, []);
  const onJob = useCallback((id: string) => {
    setRequestedJob(id);
    setPinned(true);
  }, []);

  return (
    <div className="app">
      <Header />
      <div className="body">
        <Sidebar
          sites={sites}
          siteId={siteId}
          onSite={onSite}
          jobs={jobs}
          jobId={jobId}
          onJob={onJob}
        />
        <MapPanel sites={sites} site={site} jobs={jobs} job={job} />
      </div>
    </div>
  );
}
