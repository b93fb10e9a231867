/** Data extent, fitting the view to it, and the metric helpers behind the grid and scale bar. */
import type {CoordMode, Position2, TrackRow} from './rows';

/** [minX, minY, maxX, maxY] (lon/lat in geo mode, image pixels in pixel mode). */
export type Bounds = [number, number, number, number];

export interface GeoViewState {
  longitude: number;
  latitude: number;
  zoom: number;
  pitch: number;
  bearing: number;
  minZoom: number;
  maxZoom: number;
}

export interface OrthoViewState {
  target: [number, number, number];
  zoom: number;
  minZoom: number;
  maxZoom: number;
}

/** Web-Mercator world size at zoom 0, in deck.gl's 512-px tiles. */
const TILE_SIZE = 512;
const EARTH_CIRCUMFERENCE_M = 40075016.686;
export const GEO_MAX_ZOOM = 22;
export const GEO_MIN_ZOOM = 2;

export function boundsOf(paths: Iterable<readonly Position2[]>): Bounds | null {
  let minX = Number.POSITIVE_INFINITY;
  let minY = Number.POSITIVE_INFINITY;
  let maxX = Number.NEGATIVE_INFINITY;
  let maxY = Number.NEGATIVE_INFINITY;
  for (const path of paths) {
    for (const [x, y] of path) {
      if (x < minX) minX = x;
      if (y < minY) minY = y;
      if (x > maxX) maxX = x;
      if (y > maxY) maxY = y;
    }
  }
  return Number.isFinite(minX) ? [minX, minY, maxX, maxY] : null;
}

export function rowsBounds(rows: readonly TrackRow[]): Bounds | null {
  return boundsOf(rows.map((r) => r.path));
}

export function boundsCenter(b: Bounds): Position2 {
  return [(b[0] + b[2]) / 2, (b[1] + b[3]) / 2];
}

/** Metres per degree of longitude and of latitude at a latitude (local flat approximation). */
export function metersPerDegree(lat: number): [number, number] {
  const mPerDegLat = EARTH_CIRCUMFERENCE_M / 360;
  return [mPerDegLat * Math.cos((lat * Math.PI) / 180), mPerDegLat];
}

/** Width and height of geo bounds in metres. */
export function boundsSizeMeters(b: Bounds): [number, number] {
  const [mx, my] = metersPerDegree((b[1] + b[3]) / 2);
  return [(b[2] - b[0]) * mx, (b[3] - b[1]) * my];
}

/** Ground metres covered by one screen pixel in deck.gl's MapView at a zoom and latitude. */
export function metersPerPixel(latitude: number, zoom: number): number {
  return (EARTH_CIRCUMFERENCE_M * Math.cos((latitude * Math.PI) / 180)) / (TILE_SIZE * 2 ** zoom);
}

function lngToWorldX(lng: number): number {
  return (TILE_SIZE * (lng + 180)) / 360;
}

function latToWorldY(lat: number): number {
  const phi = (lat * Math.PI) / 180;
  return (TILE_SIZE * (Math.PI - Math.log(Math.tan(Math.PI / 4 + phi / 2)))) / (2 * Math.PI);
}

function worldYToLat(y: number): number {
  const n = Math.PI - (2 * Math.PI * y) / TILE_SIZE;
  return (180 / Math.PI) * Math.atan(Math.sinh(n));
}

export interface FitOptions {
  width: number;
  height: number;
  /** screen pixels kept free around the data */
  padding?: number;
  /** smallest extent the fit will zoom to (metres in geo mode, pixels in pixel mode) */
  minExtent?: number;
}

function usable(width: number, height: number, padding: number): [number, number] {
  return [Math.max(width - 2 * padding, 1), Math.max(height - 2 * padding, 1)];
}

/** A MapView state (Web Mercator) showing `b` inside the viewport. */
export function fitGeo(b: Bounds, {width, height, padding = 48, minExtent = 40}: FitOptions) {
  const [w, h] = usable(width, height, padding);
  const x0 = lngToWorldX(b[0]);
  const x1 = lngToWorldX(b[2]);
  const y0 = latToWorldY(b[3]);
  const y1 = latToWorldY(b[1]);
  const lat = (b[1] + b[3]) / 2;
  // A minimum extent in world units (so a single point does not zoom to infinity).
  const minWorld = minExtent / metersPerPixel(lat, 0);
  const dx = Math.max(x1 - x0, minWorld);
  const dy = Math.max(y1 - y0, minWorld);
  const zoom = Math.min(GEO_MAX_ZOOM, Math.max(GEO_MIN_ZOOM, Math.log2(Math.min(w / dx, h / dy))));
  const view: GeoViewState = {
    longitude: (b[0] + b[2]) / 2,
    latitude: worldYToLat((y0 + y1) / 2),
    zoom,
    pitch: 0,
    bearing: 0,
    minZoom: GEO_MIN_ZOOM,
    maxZoom: GEO_MAX_ZOOM,
  };
  return view;
}

/** An OrthographicView state (flipY, image y down) showing `b` inside the viewport. */
export function fitOrtho(b: Bounds, {width, height, padding = 48, minExtent = 20}: FitOptions) {
  const [w, h] = usable(width, height, padding);
  const dx = Math.max(b[2] - b[0], minExtent);
  const dy = Math.max(b[3] - b[1], minExtent);
  const zoom = Math.log2(Math.min(w / dx, h / dy));
  const [cx, cy] = boundsCenter(b);
  const view: OrthoViewState = {target: [cx, cy, 0], zoom, minZoom: zoom - 4, maxZoom: zoom + 6};
  return view;
}

export type ViewStateFor<M extends CoordMode> = M extends 'geo' ? GeoViewState : OrthoViewState;

/** 1, 2, 5 × 10^n nearest below-or-equal x. */
export function niceFloor(x: number): number {
  if (!(x > 0) || !Number.isFinite(x)) return 1;
  const exp = 10 ** Math.floor(Math.log10(x));
  const m = x / exp;
  return (m >= 5 ? 5 : m >= 2 ? 2 : 1) * exp;
}

export interface ScaleBar {
  /** bar length in screen pixels */
  px: number;
  /** label, e.g. "50 m", "1 km", "200 px" */
  label: string;
  value: number;
}

/**
 * The longest nice-valued scale bar no longer than `maxPx` screen pixels, for a given number of
 * data units (metres or image pixels) per screen pixel.
 */
export function scaleBar(unitsPerPixel: number, unit: 'm' | 'px', maxPx = 120): ScaleBar {
  const value = niceFloor(unitsPerPixel * maxPx);
  const px = value / unitsPerPixel;
  let label = `${formatNumber(value)} ${unit}`;
  if (unit === 'm' && value >= 1000) label = `${formatNumber(value / 1000)} km`;
  return {px, label, value};
}

function formatNumber(v: number): string {
  return Number.isInteger(v) ? String(v) : v.toPrecision(2).replace(/\.?0+$/, '');
}
