#!/usr/bin/env node
/**
 * End-to-end smoke test of the SIMT portal against a running API (which serves frontend/dist).
 *
 *   SIMT_URL=http://127.0.0.1:8000 node frontend/e2e/smoke.mjs
 *
 * Opens the portal in headless Debian Chromium (playwright-core, no downloaded browser), waits
 * for window.__SIMT_READY__.tracks > 0, takes a screenshot and checks FROM THE SCREENSHOT PIXELS
 * that trajectories were drawn: pixels in the speed-ramp colours inside the map area, outside the
 * HTML overlays (legend, controls), must reach a threshold. Prints one line of JSON; exits 0 on
 * success, 1 on failure.
 *
 * Environment:
 *   SIMT_URL         portal URL (default http://127.0.0.1:8000)
 *   SIMT_SCREENSHOT  where to write the PNG (default /tmp/simt-smoke.png)
 *   SIMT_TIMEOUT_MS  how long to wait for the tracks layer (default 60000)
 *   SIMT_MIN_PIXELS  ramp-coloured pixels required (default 500)
 *   CHROMIUM_PATH    browser binary (default /usr/bin/chromium)
 */
import {readFileSync} from 'node:fs';
import {dirname, join} from 'node:path';
import {fileURLToPath} from 'node:url';
import {chromium} from 'playwright-core';
import {PNG} from 'pngjs';

const here = dirname(fileURLToPath(import.meta.url));
const URL_ = process.env.SIMT_URL || 'http://127.0.0.1:8000';
const SHOT = process.env.SIMT_SCREENSHOT || '/tmp/simt-smoke.png';
const TIMEOUT = Number(process.env.SIMT_TIMEOUT_MS || 60000);
const MIN_PIXELS = Number(process.env.SIMT_MIN_PIXELS || 500);
const CHROMIUM = process.env.CHROMIUM_PATH || '/usr/bin/chromium';
const VIEWPORT = {width: 1440, height: 900};

// Playwright gives every launch a fresh temporary profile (the --user-data-dir of a manual run).
const ARGS = [
  '--headless',
  '--no-sandbox',
  '--disable-gpu',
  '--disable-quic',
  '--no-first-run',
  '--disable-background-networking',
  '--disable-component-update',
  '--disable-sync',
  '--enable-unsafe-swiftshader',
];

const RAMP = JSON.parse(readFileSync(join(here, '../src/map/speed-ramp.json'), 'utf8')).stops;

/** The cell count of the next heatmap the map draws after `before` (its data-heat), or null. */
async function nextHeat(page, before) {
  return page
    .waitForFunction(
      (b) => {
        const v = document.querySelector('[data-testid="map"]')?.getAttribute('data-heat');
        return v && v !== b ? Number(v.split(':')[1]) : false;
      },
      before,
      {timeout: 30000},
    )
    .then((h) => h.jsonValue())
    .catch(() => null);
}

/** Pixels of the map area (outside the overlays) that differ between two screenshots. */
export function changedPixels(a, b, box, exclude = []) {
  let n = 0;
  const x0 = Math.max(0, Math.floor(box.x));
  const y0 = Math.max(0, Math.floor(box.y));
  const x1 = Math.min(a.width, b.width, Math.ceil(box.x + box.width));
  const y1 = Math.min(a.height, b.height, Math.ceil(box.y + box.height));
  for (let y = y0; y < y1; y++) {
    for (let x = x0; x < x1; x++) {
      if (exclude.some((r) => x >= r.x && x < r.x + r.width && y >= r.y && y < r.y + r.height))
        continue;
      const i = (y * a.width + x) * 4;
      const j = (y * b.width + x) * 4;
      const d =
        Math.abs(a.data[i] - b.data[j]) +
        Math.abs(a.data[i + 1] - b.data[j + 1]) +
        Math.abs(a.data[i + 2] - b.data[j + 2]);
      if (d > 30) n++;
    }
  }
  return n;
}

/** 64 colours sampled along the ramp (same interpolation as src/map/colors.ts). */
export function rampSamples(stops = RAMP, n = 64) {
  const out = [];
  for (let k = 0; k < n; k++) {
    const x = (k / (n - 1)) * (stops.length - 1);
    const i = Math.min(Math.floor(x), stops.length - 2);
    const f = x - i;
    out.push(stops[i].map((a, c) => a + (stops[i + 1][c] - a) * f));
  }
  return out;
}

/**
 * Count pixels of `png` inside `box` (minus `exclude` boxes) whose colour is within `tol` of a ramp
 * sample and clearly saturated (so the grey grid, text and background never count).
 */
export function countRampPixels(png, box, exclude, {tol = 42, minChroma = 70} = {}) {
  const samples = rampSamples();
  const tol2 = tol * tol;
  const x0 = Math.max(0, Math.floor(box.x));
  const y0 = Math.max(0, Math.floor(box.y));
  const x1 = Math.min(png.width, Math.ceil(box.x + box.width));
  const y1 = Math.min(png.height, Math.ceil(box.y + box.height));
  let count = 0;
  let area = 0;
  for (let y = y0; y < y1; y++) {
    for (let x = x0; x < x1; x++) {
      if (exclude.some((b) => x >= b.x && x < b.x + b.width && y >= b.y && y < b.y + b.height)) {
        continue;
      }
      area++;
      const o = (y * png.width + x) * 4;
      const r = png.data[o];
      const g = png.data[o + 1];
      const b = png.data[o + 2];
      if (Math.max(r, g, b) - Math.min(r, g, b) < minChroma) continue;
      for (const s of samples) {
        const d = (r - s[0]) ** 2 + (g - s[1]) ** 2 + (b - s[2]) ** 2;
        if (d <= tol2) {
          count++;
          break;
        }
      }
    }
  }
  return {count, area};
}

/** The outcome of a run: `[result, exitCode]`; printed and exited on only after Chromium closed. */
function finish(result, code) {
  return [result, code];
}

function report([result, code]) {
  process.stdout.write(`${JSON.stringify(result)}\n`);
  if (code !== 0) process.stderr.write(`SIMT smoke FAILED: ${result.error}\n`);
  process.exitCode = code;
}

async function main() {
  const started = Date.now();
  const result = {ok: false, url: URL_, screenshot: SHOT, threshold: MIN_PIXELS};
  let browser;
  try {
    browser = await chromium.launch({executablePath: CHROMIUM, headless: true, args: ARGS});
  } catch (err) {
    return finish(
      {...result, error: `cannot launch ${CHROMIUM}: ${err.message.split('\n')[0]}`},
      1,
    );
  }
  const consoleErrors = [];
  try {
    const page = await browser.newPage({viewport: VIEWPORT, deviceScaleFactor: 1});
    page.on('console', (m) => m.type() === 'error' && consoleErrors.push(m.text().slice(0, 300)));
    page.on('pageerror', (e) => consoleErrors.push(`pageerror: ${e.message.slice(0, 300)}`));
    try {
      await page.goto(URL_, {waitUntil: 'domcontentloaded', timeout: TIMEOUT});
    } catch (err) {
      return finish({...result, error: `cannot open ${URL_}: ${err.message.split('\n')[0]}`}, 1);
    }
    try {
      await page.waitForFunction(() => (window.__SIMT_READY__?.tracks ?? 0) > 0, null, {
        timeout: Math.max(1000, TIMEOUT - (Date.now() - started)),
        polling: 250,
      });
    } catch {
      // Say why: the portal's own empty/error state, or what the ready flag says.
      const why = await page
        .evaluate(() => {
          const state = document.querySelector('[data-testid^="state-"]');
          // The rendered text keeps the line breaks between title and message.
          // biome-ignore lint/performance/useDomNodeTextContent: rendered text wanted here
          const raw = state instanceof HTMLElement ? state.innerText : '';
          return {
            ready: window.__SIMT_READY__ ?? null,
            state: state?.getAttribute('data-testid') ?? null,
            text: raw.replace(/\s+/g, ' ').trim().slice(0, 400) || null,
          };
        })
        .catch(() => ({}));
      await page.screenshot({path: SHOT}).catch(() => {});
      const reason = why.ready
        ? `the selected job has ${why.ready.tracks} tracks`
        : why.state
          ? `the page shows ${why.state}: ${why.text}`
          : 'window.__SIMT_READY__ never appeared';
      return finish(
        {
          ...result,
          ...why,
          consoleErrors,
          error: `no tracks rendered within ${TIMEOUT} ms (${reason})`,
        },
        1,
      );
    }
    // Keep the pointer off the map (no tooltip / highlight) and let the compositor catch up.
    await page.mouse.move(1, 1);
    await page.evaluate(
      () =>
        new Promise((r) =>
          requestAnimationFrame(() => requestAnimationFrame(() => setTimeout(r, 300))),
        ),
    );
    const ready = await page.evaluate(() => window.__SIMT_READY__);
    const box = await page.locator('[data-testid="map"]').boundingBox();
    const exclude = await page.$$eval('[data-testid="map"] [data-overlay]', (els) =>
      els.map((e) => {
        const r = e.getBoundingClientRect();
        return {x: r.x - 2, y: r.y - 2, width: r.width + 4, height: r.height + 4};
      }),
    );
    const buffer = await page.screenshot({path: SHOT});
    if (!box) return finish({...result, ready, error: 'no [data-testid="map"] element'}, 1);
    // the job's stored warnings, as the info card lists them (opened when behind the toggle)
    const toggle = page.locator('[data-testid="warnings-toggle"]');
    if ((await toggle.count()) && (await toggle.getAttribute('aria-expanded')) !== 'true') {
      await toggle.click();
    }
    const warnings = await page.locator('[data-testid="job-warnings"] li').count();
    // ... and marks the scanlines they concern in the scanline list
    const list = page.locator('[data-testid="scanlines-toggle"]');
    if ((await list.count()) && (await list.getAttribute('aria-expanded')) !== 'true') {
      await list.click();
    }
    const scanlineWarnings = await page.locator('[data-testid="scanline-warning"]').count();
    // the counts download link serves the job's count table
    const countsHref = await page.locator('[data-testid="download-counts"]').getAttribute('href');
    const countsRes = countsHref ? await page.request.get(new URL(countsHref, URL_).href) : null;
    const countsHeader = countsRes?.ok() ? (await countsRes.text()).split('\n')[0] : null;
    // ... and the vehicles link the job's vehicle table (one row per vehicle)
    const vehiclesHref = await page
      .locator('[data-testid="download-vehicles"]')
      .getAttribute('href');
    const vehiclesRes = vehiclesHref
      ? await page.request.get(new URL(vehiclesHref, URL_).href)
      : null;
    const vehicleRows = vehiclesRes?.ok()
      ? (await vehiclesRes.text()).trim().split('\n').length - 1
      : null;
    // the legend explains the faded (inferred) stretches when the job has any
    const inferredLegend = await page.locator('[data-testid="legend-inferred"]').count();
    const png = PNG.sync.read(buffer);
    const {count, area} = countRampPixels(png, box, exclude);
    // the speed and traffic heatmaps: the map reports the cells it drew (data-heat), the legend
    // its ramp, and the screenshot changes under the dimmed tracks
    const heat = {};
    for (const metric of ['speed', 'traffic']) {
      const button = page.locator(`[data-testid="view-${metric}"]`);
      if (!(await button.count()) || (await button.isDisabled())) {
        heat[metric] = {disabled: true};
        continue;
      }
      await button.click();
      const drawn = await page
        .waitForFunction(
          (m) => {
            const el = document.querySelector('[data-testid="map"]');
            const v = el?.getAttribute('data-heat') ?? '';
            return v.startsWith(`${m}:`) ? Number(v.split(':')[1]) : false;
          },
          metric,
          {timeout: 30000},
        )
        .then((h) => h.jsonValue())
        .catch(() => 0);
      await page.evaluate(
        () => new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r))),
      );
      const legend = await page
        .locator(`[data-testid="heat-legend"][data-metric="${metric}"]`)
        .count();
      const shot = PNG.sync.read(
        await page.screenshot({path: SHOT.replace(/(\.png)?$/, `-${metric}.png`)}),
      );
      // the overlays as they are now (the legend grew a heatmap ramp), and as they were
      const now = await page.$$eval('[data-testid="map"] [data-overlay]', (els) =>
        els.map((e) => {
          const r = e.getBoundingClientRect();
          return {x: r.x - 2, y: r.y - 2, width: r.width + 4, height: r.height + 4};
        }),
      );
      heat[metric] = {
        cells: drawn,
        legend,
        changedPixels: changedPixels(png, shot, box, [...exclude, ...now]),
      };
    }
    // a coarser cell (the third size offered: 5 m, or 16 px): the map draws the API's new cells
    const cellSelect = page.locator('[data-testid="heat-cell"]');
    if (await cellSelect.count()) {
      const before = await page.locator('[data-testid="map"]').getAttribute('data-heat');
      const value = await cellSelect.locator('option').nth(2).getAttribute('value');
      await cellSelect.selectOption(value ?? '');
      const cells = await nextHeat(page, before);
      heat.coarser = {cell: Number(value), cells};
      // hiding a scanline takes its points off the heatmap (the API's scanline filter)
      const first = page.locator('[data-testid="scanline-toggle"]').first();
      if (await first.count()) {
        const hiddenName = ((await first.locator('.scanline__name').textContent()) ?? '').trim();
        const was = await page.locator('[data-testid="map"]').getAttribute('data-heat');
        await first.click();
        const left = await nextHeat(page, was);
        heat.hidden = {scanline: hiddenName.replace(/\s*⚠$/, ''), cells: left};
        await first.click();
      }
    }
    await page
      .locator('[data-testid="view-tracks"]')
      .click()
      .catch(() => {});
    // the time-space diagram of the first listed scanline: how many tracks and paths it drew
    let tsd = null;
    const open = page.locator('[data-testid="tsd-open"]').first();
    if (await open.count()) {
      await open.click();
      const panel = page.locator('[data-testid="tsd"]');
      await panel.waitFor({timeout: 10000}).catch(() => {});
      if (await panel.count()) {
        tsd = {
          scanline: await panel.getAttribute('data-scanline'),
          tracks: Number(await panel.getAttribute('data-tracks')),
          paths: Number(await panel.getAttribute('data-paths')),
          svgPaths: await panel.locator('svg path').count(),
        };
        await page.screenshot({path: SHOT.replace(/(\.png)?$/, '-tsd.png')});
      }
    }
    const out = {
      ...result,
      ok: count >= MIN_PIXELS,
      tracks: ready?.tracks,
      job: ready?.job,
      mode: ready?.mode,
      rampPixels: count,
      warnings,
      scanlineWarnings,
      countsHeader,
      vehicleRows,
      inferredLegend,
      heat,
      tsd,
      mapPixels: area,
      elapsedMs: Date.now() - started,
      ...(consoleErrors.length ? {consoleErrors} : {}),
    };
    if (!out.ok) {
      return finish(
        {...out, error: `only ${count} speed-ramp pixels on the map (need ≥ ${MIN_PIXELS})`},
        1,
      );
    }
    return finish(out, 0);
  } finally {
    await browser.close().catch(() => {});
  }
}

if (process.argv[1] && fileURLToPath(import.meta.url) === process.argv[1]) {
  // A hung browser must not hang CI: give up well after the page timeout.
  setTimeout(() => {
    report([{ok: false, url: URL_, error: `smoke test hung for ${TIMEOUT + 60000} ms`}, 1]);
    process.exit(1);
  }, TIMEOUT + 60000).unref();
  main()
    .then(report)
    .catch((err) => report([{ok: false, url: URL_, error: String(err?.stack || err)}, 1]));
}
