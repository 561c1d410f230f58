// How the page keeps up with a busy fleet (not part of `make test`; docs/live-view.md,
// "Speed"): musel serve --http with N simulated robots walking the plant without pause, the
// page open in headless Chromium for a few seconds; prints the stream updates and fleet renders
// per second and the time of one fleet render.
// With --profile FILE it also writes the page's CPU profile of the measured seconds (Chrome's
// .cpuprofile, readable in DevTools) and prints the functions with the most self time; the
// page's layout, style and script seconds (CDP Performance.getMetrics) are printed always.
// With --trace FILE it records Chromium's timeline trace of the measured seconds instead and
// prints, per event name on the page's main thread, the milliseconds a second (inclusive).
// --serve "ARGS" adds ARGS (split at spaces) to musel serve's, e.g. "--http-scheduling idle".
//   node web/test/fleet_speed.mjs --musel BIN --source DIR --modules NODE_MODULES [--robots 50] [--seconds 10] [--serve "ARGS"] [--profile FILE | --trace FILE]
import { spawn } from 'node:child_process';
import { createRequire } from 'node:module';
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import { robot } from './robots.mjs';

const arg = (n, d) => { const i = process.argv.indexOf(n); return i >= 0 ? process.argv[i + 1] : d; };
const musel = arg('--musel'), source = arg('--source'), modules = arg('--modules');
const n = Number(arg('--robots', '50')), seconds = Number(arg('--seconds', '10'));
const profileFile = arg('--profile');
const traceFile = arg('--trace');
const { chromium } = createRequire(path.join(path.resolve(modules), 'package.json'))('playwright-core');
const dir = path.join(source, 'examples', 'robot');
const child = spawn(musel, ['serve', '--model', path.join(dir, 'plant.yaml'), '--costs', path.join(dir, 'costs.csv'),
  '--port', '0', '--http', '127.0.0.1:0', '--json', '--quiet', ...arg('--serve', '').split(' ').filter(Boolean)], { stdio: ['ignore', 'pipe', 'inherit'] });
const first = await new Promise((resolve) => { let b = ''; child.stdout.on('data', (d) => { b += d; if (b.includes('\n')) resolve(JSON.parse(b.split('\n')[0])); }); });
const http = first.http.replace(/\/$/, '');
const plant = await (await fetch(`${http}/api/plant`)).json();
const robots = Array.from({ length: n }, (_, k) => new robot(plant, k + 1));
for (const r of robots) await r.connect(first.port);
let running = true;
const walks = robots.map(async (r) => { while (running) await r.mission(); });
const profile = fs.mkdtempSync(path.join(os.tmpdir(), 'musel-chromium-'));
const context = await chromium.launchPersistentContext(profile, { executablePath: '/usr/bin/chromium', headless: true,
  args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run', '--disable-background-networking',
    '--disable-component-update', '--disable-sync'], viewport: { width: 1400, height: 1000 } });
const page = context.pages()[0] || await context.newPage();
await page.goto(`${http}/`);
await page.waitForFunction((k) => document.querySelectorAll('#fleet tbody tr').length === k, n, { timeout: 20000 });
// The renderer's own accounting of where its main thread went (seconds since it started).
const cdp = await context.newCDPSession(page);
await cdp.send('Performance.enable');
const metrics = async () => Object.fromEntries((await cdp.send('Performance.getMetrics')).metrics.map((m) => [m.name, m.value]));
if (profileFile) {
  await cdp.send('Profiler.enable');
  await cdp.send('Profiler.setSamplingInterval', { interval: 200 });
  await cdp.send('Profiler.start');
}
const traceEvents = [];
if (traceFile) {
  cdp.on('Tracing.dataCollected', (e) => traceEvents.push(...e.value));
  await cdp.send('Tracing.start', { transferMode: 'ReportEvents',
    traceConfig: { includedCategories: ['devtools.timeline', 'disabled-by-default-devtools.timeline', 'v8', 'blink'] } });
}
const m0 = await metrics();
const result = await page.evaluate(async (s) => {
  const st = window.musel.stats;
  const a = { ...st };
  await new Promise((r) => setTimeout(r, s * 1000));
  const renders = st.renders - a.renders;
  return { updates_per_s: (st.updates - a.updates) / s, renders_per_s: renders / s,
    render_ms_mean: (st.renderMs - a.renderMs) / renders, graph_ms_mean: (st.graphMs - a.graphMs) / renders, render_ms_max_ever: st.renderMsMax,
    rows: document.querySelectorAll('#fleet tbody tr').length };
}, seconds);
const m1 = await metrics();
const busy = {};
for (const k of ['TaskDuration', 'ScriptDuration', 'LayoutDuration', 'RecalcStyleDuration']) busy[k] = +((m1[k] - m0[k]) / seconds).toFixed(3);
if (profileFile) {
  const { profile } = await cdp.send('Profiler.stop');
  fs.writeFileSync(profileFile, JSON.stringify(profile));
  // Self time per function: the samples' deltas summed on the node each sample landed on.
  const self = new Map();
  const byId = new Map(profile.nodes.map((nd) => [nd.id, nd]));
  profile.samples.forEach((id, i) => {
    const f = byId.get(id).callFrame;
    const key = `${f.functionName || '(anonymous)'} ${f.url.split('/').pop()}:${f.lineNumber + 1}:${f.columnNumber + 1}`;
    self.set(key, (self.get(key) || 0) + (profile.timeDeltas[i] || 0) / 1000);
  });
  const top = [...self].sort((a, b) => b[1] - a[1]).slice(0, 25);
  for (const [k, ms] of top) console.error(`${(ms / seconds).toFixed(1).padStart(8)} ms/s  ${k}`);
}
if (traceFile) {
  const done = new Promise((r) => cdp.once('Tracing.tracingComplete', r));
  await cdp.send('Tracing.end');
  await done;
  fs.writeFileSync(traceFile, JSON.stringify({ traceEvents }));
  // The renderer's main thread: the thread named CrRendererMain of the process that ran the page.
  const mains = new Set(traceEvents.filter((e) => e.name === 'thread_name' && e.args && e.args.name === 'CrRendererMain').map((e) => `${e.pid}:${e.tid}`));
  const sum = new Map();
  for (const e of traceEvents) {
    if (e.ph !== 'X' || !mains.has(`${e.pid}:${e.tid}`)) continue;
    sum.set(e.name, (sum.get(e.name) || 0) + (e.dur || 0) / 1000);
  }
  for (const [k, ms] of [...sum].sort((a, b) => b[1] - a[1]).slice(0, 30)) console.error(`${(ms / seconds).toFixed(1).padStart(8)} ms/s  ${k}`);
}
const events = robots.reduce((k, r) => k + r.missions, 0);
running = false;
await Promise.allSettled(walks);
// The rows out of view are left alone while the fleet runs: scrolled into view, the last one
// must show its session as the DCM has it now (the robots have stopped).
const fleetNow = await (await fetch(`${http}/api/fleet`)).json();
const lastSession = fleetNow.sessions.reduce((a, b) => (a.id > b.id ? a : b));
const lastRow = page.locator(`#fleet tr[data-session="${lastSession.id}"]`);
await lastRow.scrollIntoViewIfNeeded();
await page.waitForFunction(([id, missions]) => document.querySelector(`#fleet tr[data-session="${id}"] td.missions`).textContent === String(missions),
  [lastSession.id, lastSession.missions], { timeout: 10000 });
result.last_row_up_to_date = true;
console.log(JSON.stringify({ robots: n, missions_during_run: events, ...result, per_second: busy, load: os.loadavg()[0] }));
await context.close();
fs.rmSync(profile, { recursive: true, force: true });
for (const r of robots) r.close();
child.kill('SIGTERM');
