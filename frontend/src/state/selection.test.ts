import {describe, expect, it} from 'vitest';
import {job, SITES} from '../__fixtures__/tracks';
import {jobsPollMs, pickJob, pickSite, readUrlSelection, writeUrlSelection} from './selection';

describe('site selection', () => {
  it('prefers the requested site, then the first site with jobs', () => {
    expect(pickSite(SITES, 'empty')).toBe('empty');
    expect(pickSite(SITES, null)).toBe('route18');
    expect(pickSite(SITES, 'gone')).toBe('route18');
    expect(pickSite([], null)).toBeNull();
    expect(pickSite([{...SITES[0]!}], null)).toBe('empty');
  });
});

describe('job selection', () => {
  const jobs = [
    job('new', 'running'),
    job('ok2', 'succeeded'),
    job('bad', 'failed'),
    job('ok1', 'succeeded'),
  ];

  it('defaults to the newest succeeded job', () => {
    expect(pickJob(jobs, null, false)).toBe('ok2');
    expect(pickJob(jobs, 'ok1', false)).toBe('ok2');
  });

  it('keeps a job the user picked while it exists', () => {
    expect(pickJob(jobs, 'bad', true)).toBe('bad');
    expect(pickJob(jobs, 'gone', true)).toBe('ok2');
  });

  it('falls back to the newest job when none succeeded', () => {
    expect(pickJob([job('q', 'queued'), job('f', 'failed')], null, false)).toBe('q');
    expect(pickJob([], null, false)).toBeNull();
  });

  it('polls fast only while a job is queued or running', () => {
    expect(jobsPollMs(jobs, null)).toBeLessThanOrEqual(2000);
    expect(jobsPollMs([job('q', 'queued')], null)).toBeLessThanOrEqual(2000);
    expect(jobsPollMs([job('ok', 'succeeded')], null)).toBeGreaterThan(2000);
    expect(jobsPollMs(undefined, new Error('down'))).toBeGreaterThan(2000);
  });
});

describe('URL state', () => {
  it('round-trips site and job', () => {
    const search = writeUrlSelection('?x=1', 'route18', 'ok2');
    expect(readUrlSelection(search)).toEqual({site: 'route18', job: 'ok2'});
    expect(new URLSearchParams(search).get('x')).toBe('1');
    expect(writeUrlSelection('?job=a', 's', null)).toBe('?site=s');
    expect(readUrlSelection('')).toEqual({site: null, job: null});
  });
});
