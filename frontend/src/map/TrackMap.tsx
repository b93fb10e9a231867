import {MapView, OrthographicView, type PickingInfo} from '@deck.gl/core';
import {DeckGL} from '@deck.gl/react';
import {useCallback, useEffect, useMemo, useRef, useState} from 'react';
import {api} from '../api/client';
import type {Job} from '../api/types';
import {Legend} from '../components/Legend';
import {RATES, type Rate, TimeControls} from '../components/TimeControls';
import {TimeSpace} from '../components/TimeSpace';
import {Tooltip} from '../components/Tooltip';
import {formatDuration, formatRelative, formatSpeed, shortId} from '../format';
import {useElementSize} from '../hooks/useElementSize';
import {useResource} from '../hooks/useResource';
import {
  fitGeo,
  fitOrtho,
  type GeoViewState,
  metersPerPixel,
  type OrthoViewState,
  rowsBounds,
  scaleBar,
} from './bounds';
import {speedDomain} from './colors';
import {makeGrid} from './grid';
import {type HeatCell, type HeatMetric, hasSpeeds, heatCells, heatDomain} from './heat';
import {makeHeatLayer} from './layers/heat';
import {makeExtentLayer, makeFrameLayer, makeGridLayer} from './layers/reference';
import {makeTracksLayer} from './layers/tracks';
import {type Head, headsAt, makeHeadsLayer, makeTripsLayer} from './layers/trips';
import {KMH, type TrackRow, type TrackSet, timeExtent} from './rows';
import {frameSize, scanlineStats, summaryFacts, summaryWarnings} from './stats';

export interface TrackMapProps {
  set: TrackSet;
  job: Job;
}

type ViewState = GeoViewState | OrthoViewState;

interface HeatHover {
  cell: HeatCell;
  x: number;
  y: number;
}

/** What the map shows: the trajectories, or a heatmap of their points under them (dimmed). */
type MapView_ = 'tracks' | HeatMetric;

const VIEWS: readonly {id: MapView_; label: string; title: string}[] = [
  {id: 'tracks', label: 'Tracks', title: 'Trajectories coloured by speed'},
  {
    id: 'speed',
    label: 'Speed map',
    title: '85th-percentile speed of the points in each cell',
  },
  {id: 'traffic', label: 'Traffic map', title: 'Vehicles that drove through each cell'},
];

/** Heatmap cell sizes offered per coordinate mode; `api` is the API's default (sent as none). */
const CELL_SIZES = {
  geo: {sizes: [1, 2, 5, 10], unit: 'm', api: 2},
  pixel: {sizes: [4, 8, 16, 32], unit: 'px', api: 8},
} as const;

interface Hover {
  row: TrackRow;
  x: number;
  y: number;
  speedNow?: number | null;
  measuredNow?: boolean | null;
}

const GEO_VIEW = new MapView({id: 'map', repeat: false});
const ORTHO_VIEW = new OrthographicView({id: 'ortho', flipY: true});
const CONTROLLER = {dragRotate: false, touchRotate: false, keyboard: true, doubleClickZoom: true};

function getCursor({isDragging, isHovering}: {isDragging: boolean; isHovering: boolean}) {
  return isDragging ? 'grabbing' : isHovering ? 'pointer' : 'grab';
}

/** The job's downloads in the info card (the API's CSV endpoints). */
const DOWNLOADS = [
  {
    path: 'tracks.csv',
    label: 'Download CSV',
    title: 'Trajectories: one row per vehicle per frame',
    testId: 'download-csv',
  },
  {
    path: 'counts.csv',
    label: 'Counts CSV',
    title: 'Vehicles per scanline and 15-minute interval',
    testId: 'download-counts',
  },
  {
    path: 'vehicles.csv',
    label: 'Vehicles CSV',
    title: 'One row per vehicle: entry and exit times, travel time, speeds',
    testId: 'download-vehicles',
  },
] as const;

/** Trail length of the replay: about 8% of the time span, 3–15 s. */
export function trailLengthFor(t0: number, t1: number): number {
  return Math.min(15, Math.max(3, (t1 - t0) * 0.08));
}

/** deck.gl map of one job's trajectories, with replay, legend, scale bar and tooltips. */
export function TrackMap({set, job}: TrackMapProps) {
  const jobId = job.id;
  const containerRef = useRef<HTMLDivElement>(null);
  const {width, height} = useElementSize(containerRef);
  const [hidden, setHidden] = useState<ReadonlySet<string>>(new Set());
  const [userView, setUserView] = useState<ViewState | null>(null);
  const [hover, setHover] = useState<Hover | null>(null);
  const [playing, setPlaying] = useState(false);
  const [replay, setReplay] = useState(false);
  const [replayUsed, setReplayUsed] = useState(false);
  if (replay && !replayUsed) setReplayUsed(true);
  const [rate, setRate] = useState<Rate>(RATES[1]);
  const readyRef = useRef(false);
  const [heatView, setHeatView] = useState<MapView_>('tracks');
  // the scanline whose time-space diagram is open
  const [tsd, setTsd] = useState<string | null>(null);
  const [heatHover, setHeatHover] = useState<HeatHover | null>(null);
  const heatMetric = heatView === 'tracks' ? null : heatView;
  // fetched on first use, kept while the job stays selected
  const [heatUsed, setHeatUsed] = useState(false);
  if (heatMetric && !heatUsed) setHeatUsed(true);
  // cell size: the API's default (undefined: 2 m, or 8 px) or a user's choice
  const [heatCell, setHeatCell] = useState<number | undefined>(undefined);
  // the scanlines shown (all: no filter), so that hiding a scanline takes it off the heatmap too
  const stats = useMemo(() => scanlineStats(set.rows), [set]);
  const shownScanlines = useMemo(
    () => (hidden.size ? stats.map((st) => st.id).filter((id) => !hidden.has(id)) : null),
    [stats, hidden],
  );
  const heatKey = `heat:${jobId}:${heatCell ?? ''}:${shownScanlines?.join('\u0000') ?? '*'}`;
  const heatRes = useResource(heatUsed ? heatKey : null, (signal) =>
    api.heatmap(jobId, signal, heatCell, shownScanlines ?? undefined),
  );
  const cells = useMemo(() => (heatRes.data ? heatCells(heatRes.data) : []), [heatRes.data]);
  const heatDom = useMemo(
    () => (heatMetric ? heatDomain(cells, heatMetric) : null),
    [cells, heatMetric],
  );
  const cellLabel = heatRes.data ? `${heatRes.data.cell} ${heatRes.data.cell_units}` : '';

  const {mode, unit} = set;
  const rows = useMemo(
    () => (hidden.size ? set.rows.filter((r) => !hidden.has(r.scanlineId)) : set.rows),
    [set, hidden],
  );
  const bounds = useMemo(() => rowsBounds(set.rows), [set]);
  const grid = useMemo(() => (bounds ? makeGrid(bounds, mode) : null), [bounds, mode]);
  const domain = useMemo(
    () =>
      speedDomain(
        set.rows.flatMap((r) => r.speeds),
        unit === KMH ? 20 : 50,
      ),
    [set, unit],
  );
  const [t0, t1] = useMemo(() => timeExtent(set.rows), [set]);
  const trailLength = trailLengthFor(t0, t1);
  const [time, setTime] = useState(t0);
  const warnings = useMemo(() => summaryWarnings(job.summary), [job.summary]);
  const warned = useMemo(() => {
    const by = new Map<string, string[]>();
    for (const w of warnings)
      if (w.scanline) by.set(w.scanline, [...(by.get(w.scanline) ?? []), w.message]);
    return by;
  }, [warnings]);
  const [showScanlines, setShowScanlines] = useState(() => stats.length <= 6);
  // a few warnings are shown at once; a longer list waits behind its toggle
  const [showWarnings, setShowWarnings] = useState(() => warnings.length <= 2);
  const anyUnknown = useMemo(() => set.rows.some((r) => r.speeds.some((s) => s === null)), [set]);
  const hasS = useMemo(() => set.rows.some((r) => r.s !== null), [set]);
  const anyInferred = useMemo(
    () => set.rows.some((r) => r.measured?.some((m) => !m) ?? false),
    [set],
  );

  const fitted = useMemo<ViewState | null>(() => {
    if (!bounds || width === 0 || height === 0) return null;
    const opts = {width, height, padding: Math.min(72, Math.min(width, height) * 0.12)};
    return mode === 'geo' ? fitGeo(bounds, opts) : fitOrtho(bounds, opts);
  }, [bounds, width, height, mode]);
  const view = userView ?? fitted;

  // Replay clock: advances with requestAnimationFrame, wraps after the last trail has faded.
  useEffect(() => {
    if (!playing) return;
    let raf = 0;
    let last = performance.now();
    const tick = (now: number) => {
      const dt = Math.min(1, (now - last) / 1000); // a hidden tab must not jump far
      last = now;
      setTime((t) => {
        const next = t + dt * rate;
        return next > t1 + trailLength ? t0 : next;
      });
      raf = requestAnimationFrame(tick);
    };
    raf = requestAnimationFrame(tick);
    return () => cancelAnimationFrame(raf);
  }, [playing, rate, t0, t1, trailLength]);

  useEffect(
    () => () => {
      window.__SIMT_READY__ = undefined;
    },
    [],
  );

  const gridLayer = useMemo(() => makeGridLayer(grid?.lines ?? []), [grid]);
  const extentLayer = useMemo(() => makeExtentLayer(bounds), [bounds]);
  const frame = mode === 'pixel' ? frameSize(job.summary) : null;
  const frameW = frame?.[0] ?? 0;
  const frameH = frame?.[1] ?? 0;
  const frameLayer = useMemo(
    () => makeFrameLayer(frameW && frameH ? [frameW, frameH] : null),
    [frameW, frameH],
  );
  const tracksLayer = useMemo(
    () => makeTracksLayer(rows, {domain, dimmed: replay || heatMetric !== null}),
    [rows, domain, replay, heatMetric],
  );
  const heatLayer = useMemo(
    () =>
      heatMetric && heatDom && cells.length
        ? makeHeatLayer(cells, {metric: heatMetric, domain: heatDom})
        : null,
    [cells, heatMetric, heatDom],
  );
  const heads = useMemo<Head[]>(() => (replay ? headsAt(rows, time) : []), [rows, time, replay]);
  // Every layer is memoised: a React re-render (the job list polls) must hand deck.gl the same
  // layer instances, or it redraws the whole map for nothing.
  const tripsLayer = useMemo(
    () =>
      // Built on first use (its attributes cost as much as the paths'), then toggled by `visible`.
      replayUsed
        ? makeTripsLayer(rows, {domain, currentTime: time, trailLength, visible: replay})
        : null,
    [replayUsed, rows, domain, time, trailLength, replay],
  );
  const headsLayer = useMemo(
    () => makeHeadsLayer(heads, {domain, currentTime: time, visible: replay}),
    [heads, domain, time, replay],
  );
  const layers = useMemo(
    () => [gridLayer, frameLayer, extentLayer, heatLayer, tracksLayer, tripsLayer, headsLayer],
    [gridLayer, frameLayer, extentLayer, heatLayer, tracksLayer, tripsLayer, headsLayer],
  );

  const onPlay = useCallback(
    (p: boolean) => {
      if (p && (!replay || time >= t1)) setTime(t0);
      setReplay(true);
      setPlaying(p);
    },
    [replay, time, t0, t1],
  );

  // Space plays and pauses, Escape shows all (unless a form control has the focus).
  useEffect(() => {
    const onKey = (e: KeyboardEvent) => {
      const target = e.target as HTMLElement | null;
      if (target?.closest('input, select, textarea, button, a')) return;
      if (e.key === ' ') {
        e.preventDefault();
        onPlay(!playing);
      } else if (e.key === 'Escape') {
        setPlaying(false);
        setReplay(false);
      }
    };
    window.addEventListener('keydown', onKey);
    return () => window.removeEventListener('keydown', onKey);
  }, [onPlay, playing]);

  const onHover = useCallback((info: PickingInfo) => {
    const obj = info.object as TrackRow | Head | HeatCell | undefined;
    setHeatHover(null);
    if (!obj) {
      setHover(null);
      return;
    }
    if ('polygon' in obj) {
      setHover(null);
      setHeatHover({cell: obj, x: info.x, y: info.y});
      return;
    }
    if ('row' in obj) {
      setHover({
        row: obj.row,
        x: info.x,
        y: info.y,
        speedNow: obj.speed,
        measuredNow: obj.measured,
      });
    } else setHover({row: obj, x: info.x, y: info.y});
  }, []);

  const onAfterRender = useCallback(() => {
    // the heatmap drawn (for the browser test): its cell count and what it shows
    const heatDrawn = heatLayer ? `${heatMetric}:${cells.length}` : '';
    if (containerRef.current && containerRef.current.dataset.heat !== heatDrawn) {
      containerRef.current.dataset.heat = heatDrawn;
    }
    if (readyRef.current) return;
    readyRef.current = true;
    window.__SIMT_READY__ = {tracks: set.rows.length, job: jobId, mode};
    containerRef.current?.setAttribute('data-ready', 'true');
  }, [set, jobId, mode, heatLayer, heatMetric, cells]);

  const zoomBy = (dz: number) => {
    if (!view) return;
    setUserView({...view, zoom: Math.min(view.maxZoom, Math.max(view.minZoom, view.zoom + dz))});
  };

  const scale = useMemo(() => {
    if (!view) return null;
    if ('latitude' in view) return scaleBar(metersPerPixel(view.latitude, view.zoom), 'm');
    return scaleBar(1 / 2 ** view.zoom, 'px');
  }, [view]);

  const toggleScanline = (id: string) =>
    setHidden((h) => {
      const next = new Set(h);
      if (next.has(id)) next.delete(id);
      else next.add(id);
      return next;
    });

  return (
    <div className="map" ref={containerRef} data-testid="map" data-mode={mode}>
      {view ? (
        <DeckGL
          key={mode}
          views={mode === 'geo' ? GEO_VIEW : ORTHO_VIEW}
          viewState={view as never}
          onViewStateChange={({viewState}) => setUserView(viewState as ViewState)}
          controller={CONTROLLER}
          layers={layers}
          onHover={onHover}
          onAfterRender={onAfterRender}
          getCursor={getCursor}
        />
      ) : null}

      <div className="mapinfo overlay" data-overlay="" data-testid="map-info">
        <div className="mapinfo__head">
          <span className="mapinfo__title">
            Job <span className="mono">{shortId(jobId)}</span>
          </span>
          <span className="chip" data-testid="coord-mode">
            {mode === 'geo' ? 'WGS 84 · georeferenced' : 'Image pixels · not georeferenced'}
          </span>
        </div>
        <div className="mapinfo__stats">
          <span>
            <strong data-testid="track-count">{rows.length}</strong>
            {rows.length !== set.rows.length ? ` of ${set.rows.length}` : ''} tracks
          </span>
          <span>
            <strong>{(t1 - t0).toFixed(1)}</strong> s span
          </span>
          {set.skipped ? <span className="muted">{set.skipped} without geometry</span> : null}
        </div>
        <div className="mapinfo__sub">
          <span title={job.created_at ?? ''}>uploaded {formatRelative(job.created_at)}</span>
          {typeof job.summary?.processing_s === 'number' ? null : (
            <span>processed in {formatDuration(job.started_at, job.finished_at)}</span>
          )}
          {summaryFacts(job.summary).map(([k, v]) => (
            <span key={k}>
              {k} {v}
            </span>
          ))}
          {DOWNLOADS.map((d) => (
            <a
              key={d.testId}
              className="mapinfo__download"
              href={`/api/v1/${d.path}?job=${encodeURIComponent(jobId)}`}
              download
              title={d.title}
              data-testid={d.testId}
            >
              {d.label}
            </a>
          ))}
        </div>
        <fieldset className="viewswitch" aria-label="Map view">
          {VIEWS.map((v) => {
            // a job without speeds (not georeferenced) has no speed map
            const off =
              v.id === 'speed' && (unit !== KMH || (cells.length > 0 && !hasSpeeds(cells)));
            return (
              <button
                key={v.id}
                type="button"
                className="viewswitch__btn"
                aria-pressed={heatView === v.id}
                disabled={off}
                title={off ? 'No speeds: the job is not georeferenced' : v.title}
                data-testid={`view-${v.id}`}
                onClick={() => setHeatView(v.id)}
              >
                {v.label}
              </button>
            );
          })}
          {heatMetric ? (
            <select
              className="viewswitch__cell"
              aria-label="Heatmap cell size"
              title="Cell size of the heatmap"
              data-testid="heat-cell"
              value={heatCell ?? ''}
              onChange={(e) => setHeatCell(e.target.value ? Number(e.target.value) : undefined)}
            >
              {CELL_SIZES[mode].sizes.map((c) => (
                <option key={c} value={c === CELL_SIZES[mode].api ? '' : c}>
                  {c} {CELL_SIZES[mode].unit}
                </option>
              ))}
            </select>
          ) : null}
        </fieldset>
        {heatMetric && heatRes.error ? (
          <div className="mapinfo__sub muted" data-testid="heat-error">
            Heatmap unavailable: {heatRes.error.message}
          </div>
        ) : null}
        {warnings.length ? (
          <button
            type="button"
            className="mapinfo__toggle mapinfo__toggle--warn"
            aria-expanded={showWarnings}
            data-testid="warnings-toggle"
            data-count={warnings.length}
            onClick={() => setShowWarnings((v) => !v)}
          >
            <span className={`caret${showWarnings ? ' caret--open' : ''}`} aria-hidden="true" />
            Warnings
            <span className="panel__count">{warnings.length}</span>
          </button>
        ) : null}
        {warnings.length && showWarnings ? (
          <ul className="mapinfo__warnings" aria-label="Warnings" data-testid="job-warnings">
            {warnings.map((w) => (
              <li key={`${w.scanline}:${w.code}:${w.message}`} title={w.code}>
                {w.scanline ? <strong>{w.scanline}</strong> : null} {w.message}
              </li>
            ))}
          </ul>
        ) : null}
        {stats.length > 1 || stats[0]?.id ? (
          <button
            type="button"
            className="mapinfo__toggle"
            aria-expanded={showScanlines}
            data-testid="scanlines-toggle"
            onClick={() => setShowScanlines((v) => !v)}
          >
            <span className={`caret${showScanlines ? ' caret--open' : ''}`} aria-hidden="true" />
            Scanlines
            <span className="panel__count">{stats.length}</span>
            {hidden.size ? <span className="muted">{hidden.size} hidden</span> : null}
          </button>
        ) : null}
        {showScanlines && (stats.length > 1 || stats[0]?.id) ? (
          <ul className="scanlines" aria-label="Scanlines">
            {stats.map((s) => (
              <li key={s.id} className="scanline__row">
                <button
                  type="button"
                  className={`scanline${hidden.has(s.id) ? ' is-off' : ''}`}
                  aria-pressed={!hidden.has(s.id)}
                  title={hidden.has(s.id) ? 'Show this scanline' : 'Hide this scanline'}
                  onClick={() => toggleScanline(s.id)}
                  data-testid="scanline-toggle"
                >
                  <span className="scanline__check" aria-hidden="true" />
                  <span className="scanline__name">
                    {s.id || '—'}
                    {warned.has(s.id) ? (
                      <span
                        className="scanline__warn"
                        title={warned.get(s.id)?.join('\n')}
                        role="img"
                        aria-label="has warnings"
                        data-testid="scanline-warning"
                      >
                        {' '}
                        ⚠
                      </span>
                    ) : null}
                  </span>
                  <span className="scanline__n mono">{s.count}</span>
                  <span className="scanline__v mono">{formatSpeed(s.meanSpeed, unit.label)}</span>
                </button>
                {hasS ? (
                  <button
                    type="button"
                    className="scanline__tsd"
                    aria-pressed={tsd === s.id}
                    title="Time–space diagram of this scanline"
                    aria-label={`Time-space diagram of ${s.id}`}
                    data-testid="tsd-open"
                    onClick={() => setTsd((v) => (v === s.id ? null : s.id))}
                  >
                    <svg viewBox="0 0 14 14" width="13" height="13" aria-hidden="true">
                      <path
                        d="M1.5 1.5v11h11"
                        fill="none"
                        stroke="currentColor"
                        strokeWidth="1.2"
                      />
                      <path
                        d="M3 3.5c3 0 4 1 5 3.5s2 3.5 4 3.5M3 7c2 0 3 1 4 2.5s1.5 2 3 2"
                        fill="none"
                        stroke="currentColor"
                        strokeWidth="1.2"
                      />
                    </svg>
                  </button>
                ) : null}
              </li>
            ))}
          </ul>
        ) : null}
      </div>

      <div className="mapctl overlay" data-overlay="">
        <button
          type="button"
          className="mapctl__btn"
          aria-label="Zoom in"
          onClick={() => zoomBy(1)}
        >
          +
        </button>
        <button
          type="button"
          className="mapctl__btn"
          aria-label="Zoom out"
          onClick={() => zoomBy(-1)}
        >
          −
        </button>
        <button
          type="button"
          className="mapctl__btn mapctl__btn--fit"
          aria-label="Fit to data"
          title="Fit to data"
          data-testid="fit-button"
          onClick={() => setUserView(null)}
        >
          <svg viewBox="0 0 16 16" aria-hidden="true">
            <path d="M2 6V2h4M10 2h4v4M14 10v4h-4M6 14H2v-4" />
          </svg>
        </button>
      </div>

      {mode === 'geo' ? (
        <div className="compass overlay" data-overlay="" title="North is up">
          <svg viewBox="0 0 20 26" aria-hidden="true">
            <path d="M10 2l5 12h-10z" fill="currentColor" />
            <path d="M10 24l5-10h-10z" fill="none" stroke="currentColor" strokeWidth="1" />
          </svg>
          <span>N</span>
        </div>
      ) : null}

      <div className="mapfoot">
        {scale ? (
          <div className="scalebar overlay" data-overlay="" data-testid="scale-bar">
            <div className="scalebar__bar" style={{width: `${scale.px}px`}} />
            <span className="scalebar__label mono">{scale.label}</span>
            {grid ? (
              <span className="scalebar__grid mono">
                grid {grid.step} {grid.unit}
              </span>
            ) : null}
          </div>
        ) : null}
        <TimeControls
          t0={t0}
          t1={t1}
          time={time}
          playing={playing}
          replay={replay}
          rate={rate}
          onTime={(t) => {
            setReplay(true);
            setTime(t);
          }}
          onPlay={onPlay}
          onRate={setRate}
          onShowAll={() => {
            setPlaying(false);
            setReplay(false);
          }}
        />
        <Legend
          domain={domain}
          unit={unit.label}
          showUnknown={anyUnknown}
          showInferred={anyInferred}
          heat={
            heatMetric && heatDom && cells.length
              ? {metric: heatMetric, domain: heatDom, cell: cellLabel}
              : null
          }
        />
      </div>

      {tsd !== null ? (
        <TimeSpace
          rows={set.rows}
          scanlineId={tsd}
          t0={t0}
          t1={t1}
          domain={domain}
          time={replay ? time : null}
          onClose={() => setTsd(null)}
        />
      ) : null}
      {heatHover ? (
        <div
          className="tooltip"
          style={{left: heatHover.x + 14, top: heatHover.y + 14}}
          data-testid="heat-tooltip"
        >
          <div className="tooltip__title">Cell {cellLabel}</div>
          <div>
            {heatHover.cell.vehicles} vehicle{heatHover.cell.vehicles === 1 ? '' : 's'}
            {heatHover.cell.dwellS !== null
              ? ` · ${heatHover.cell.dwellS.toFixed(1)} vehicle-s`
              : ''}
          </div>
          {heatHover.cell.p85 !== null ? (
            <div>
              85th-percentile {formatSpeed(heatHover.cell.p85, unit.label)} · mean{' '}
              {formatSpeed(heatHover.cell.mean, unit.label)}
            </div>
          ) : null}
        </div>
      ) : null}
      {hover ? (
        <Tooltip
          row={hover.row}
          x={hover.x}
          y={hover.y}
          bounds={{width, height}}
          unit={unit.label}
          {...(hover.speedNow !== undefined ? {speedNow: hover.speedNow} : {})}
          {...(hover.measuredNow !== undefined ? {measuredNow: hover.measuredNow} : {})}
        />
      ) : null}
    </div>
  );
}
