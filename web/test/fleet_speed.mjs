// How the page keeps up with a busy fleet (not part of `make test`; docs/live-view.md,
// "Speed"): musel serve --http with N simulated robots walking the plant without pause, the
// page open in headless Chromium for a few seconds; prints the stream updates and fleet renders
// per second and the time of one fleet render.
//   node web/test/fleet_speed.mjs --musel BIN --source DIR --modules NODE_MODULES [--robots 50] [--seconds 10]
import { spawn } from 'node:child_process';
import { createRequire } from 'node:module';
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import { robot } from './robots.mjs';

const arg = (n, d) => { const i = process.argv.indexOf(n); return i >= 0 ? process.argv[i + 1] : d; };
const musel = arg('--musel'), source = arg('--source'), modules = arg('--modules');
const n = Number(arg('--robots', '50')), seconds = Number(arg('--seconds', '10'));
const { chromium } = createRequire(path.join(path.resolve(modules), 'package.json'))('playwright-core');
const dir = path.join(source, 'examples', 'robot');
const child = spawn(musel, ['serve', '--model', path.join(dir, 'plant.yaml'), '--costs', path.join(dir, 'costs.csv'),
  '--port', '0', '--http', '127.0.0.1:0', '--json', '--quiet'], { stdio: ['ignore', 'pipe', 'inherit'] });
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
const result = await page.evaluate(async (s) => {
  const st = window.musel.stats;
  const a = { ...st };
  await new Promise((r) => setTimeout(r, s * 1000));
  const renders = st.renders - a.renders;
  return { updates_per_s: (st.updates - a.updates) / s, renders_per_s: renders / s,
    render_ms_mean: (st.renderMs - a.renderMs) / renders, graph_ms_mean: (st.graphMs - a.graphMs) / renders, render_ms_max_ever: st.renderMsMax,
    rows: document.querySelectorAll('#fleet tbody tr').length };
}, seconds);
const events = robots.reduce((k, r) => k + r.missions, 0);
running = false;
await Promise.allSettled(walks);
console.log(JSON.stringify({ robots: n, missions_during_run: events, ...result, load: os.loadavg()[0] }));
await context.close();
fs.rmSync(profile, { recursive: true, force: true });
for (const r of robots) r.close();
child.kill('SIGTERM');
