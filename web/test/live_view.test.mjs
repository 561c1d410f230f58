// The live view in a real browser (issue 14): musel serve --http with two simulated robots
// over TCP, the page opened in Debian's Chromium through playwright-core, and what it shows
// checked against what the DCM answers (its protocol replies, `stats`, the JSON API).
//
//   node web/test/live_view.test.mjs --musel BIN --source DIR --modules NODE_MODULES --out DIR
//
// Exit 77 (ctest: skipped) when Chromium is absent, except under CI, where that fails.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { spawn } from 'node:child_process';
import fs from 'node:fs';
import path from 'node:path';
import { robot } from './robots.mjs';
import { argumentsOf, chromiumOrSkip, launchBrowser, closeBrowser, reaped, until } from './browser.mjs';

const argument = argumentsOf('node live_view.test.mjs --musel BIN --source DIR --modules NODE_MODULES --out DIR');
const musel = path.resolve(argument('--musel'));
const source = path.resolve(argument('--source'));
const modules = path.resolve(argument('--modules'));
const out = path.resolve(argument('--out'));
const chromiumPath = argument('--chromium', process.env.MUSEL_CHROMIUM || '/usr/bin/chromium');
const robotDir = path.join(source, 'examples', 'robot');
const chromium = chromiumOrSkip('live_view', chromiumPath, modules);

fs.rmSync(out, { recursive: true, force: true });
fs.mkdirSync(out, { recursive: true });

// ---------------------------------------------------------------------------------------------
// musel serve and the browser

// Whatever failed, no server outlives the tests.
const children = reaped();

/// Starts musel serve with --json (its first stdout line says where it listens); resolves to
/// {child, port, http, stderr()}.
// --http HOST:0 takes a free port, which the --json line names.
function serve(args, name) {
  return new Promise((resolve, reject) => {
    const errFile = path.join(out, `${name}.stderr`);
    const err = fs.openSync(errFile, 'w');
    const child = spawn(musel, ['serve', '--port', '0', '--http', '127.0.0.1:0', '--json', ...args],
      { stdio: ['ignore', 'pipe', err] });
    children.push(child);
    const stderr = () => fs.readFileSync(errFile, 'utf8');
    let buf = '';
    let started = false;
    const timer = setTimeout(() => reject(new Error(`musel serve did not start within 20 s: ${stderr()}`)), 20000);
    child.stdout.setEncoding('utf8');
    child.stdout.on('data', (d) => {
      buf += d;
      const nl = buf.indexOf('\n');
      if (nl < 0 || started) return;
      started = true;
      clearTimeout(timer);
      let j;
      try {
        j = JSON.parse(buf.slice(0, nl));
      } catch {
        reject(new Error(`musel serve's first line is not JSON: ${buf.slice(0, nl)}; ${stderr()}`));
        return;
      }
      if (j.ok === false || !j.port) {
        reject(new Error(`musel serve did not start: ${buf.slice(0, nl)}; ${stderr()}`));
        return;
      }
      const http = httpAddress(j);
      if (!http) reject(new Error(`musel serve's --json line has no HTTP address: ${buf.slice(0, nl)}`));
      resolve({ child, port: j.port, http, stderr, json: j });
    });
    child.on('exit', (code) => {
      if (!started) {
        clearTimeout(timer);
        reject(new Error(`musel serve exited with ${code}: ${stderr()}`));
      }
    });
  });
}

function httpAddress(j) {
  const h = j.http;
  if (typeof h === 'string') return h.startsWith('http') ? h.replace(/\/$/, '') : `http://${h}`;
  if (h && typeof h === 'object' && h.port) return `http://${h.host || '127.0.0.1'}:${h.port}`;
  if (j.http_port) return `http://127.0.0.1:${j.http_port}`;
  return null;
}

async function stop(server) {
  if (server.child.exitCode !== null) return;
  const done = new Promise((resolve) => server.child.on('exit', resolve));
  server.child.kill('SIGTERM');
  await Promise.race([done, new Promise((r) => setTimeout(r, 5000))]);
  if (server.child.exitCode === null) server.child.kill('SIGKILL');
}

async function getJson(server, p, token) {
  const r = await fetch(server.http + p, { headers: token ? { Authorization: `Bearer ${token}` } : {} });
  const text = await r.text();
  assert.equal(r.status, 200, `GET ${p}: HTTP ${r.status}: ${text}`);
  return JSON.parse(text);
}

const launch = () => launchBrowser(chromium, chromiumPath);
const close = closeBrowser;

/// Opens the page and records what it logs and every API answer it gets.
async function open(context, url, token) {
  const page = await context.newPage();
  page.log = [];
  page.answers = [];
  page.on('console', (m) => page.log.push(`${m.type()}: ${m.text()}`));
  page.on('pageerror', (e) => page.log.push(`pageerror: ${e.message}`));
  page.on('response', (r) => page.answers.push({ url: new URL(r.url()).pathname, status: r.status() }));
  // Only the DCM: the page must need no other host (no CDN, no web fonts).
  page.foreign = [];
  await page.route('**/*', (route) => {
    const u = new URL(route.request().url());
    if (u.origin !== new URL(url).origin) {
      page.foreign.push(u.href);
      return route.abort();
    }
    return route.continue();
  });
  if (token) await page.addInitScript((t) => sessionStorage.setItem('musel.token', t), token);
  await page.goto(url);
  return page;
}

// ---------------------------------------------------------------------------------------------
// The tests

test('the live view against musel serve --http --adapt with two robots', async (t) => {
  // The robot plant with the simulator's costs; the walkers pick uncontrollable events
  // uniformly, far from those costs, so the design check fails soon with a short window and
  // the adaptive DCM redesigns (as tests/test_adapt.cpp's kill -9 test).
  const supervisors = path.join(out, 'supervisors');
  fs.mkdirSync(supervisors);
  const server = await serve(['--model', path.join(robotDir, 'plant.yaml'), '--costs',
    path.join(robotDir, 'costs.csv'), '--decide', 'uniform', '--adapt', '--forget', '100',
    '--min-visits', '50', '--supervisors', supervisors], 'serve-adapt');
  const robots = [];
  let context = null;
  t.after(async () => {
    if (context) await close(context);
    for (const r of robots) r.close();
    await stop(server);
  });
  const plant = await getJson(server, '/api/plant');
  robots.push(new robot(plant, 1), new robot(plant, 2));
  for (const r of robots) await r.connect(server.port);

  // A few missions each, until the DCM has redesigned (bounded).
  let adaptation;
  for (let round = 0; round < 400; ++round) {
    await Promise.all(robots.map((r) => r.mission()));
    if (round % 10 === 9) {
      adaptation = await getJson(server, '/api/adaptation');
      if (adaptation.redesigns.some((d) => d.generation !== null)) break;
    }
  }
  assert.ok(adaptation.redesigns.length > 0, 'no redesign after 400 missions of each robot');
  // Each robot stops where the DCM has given it a decision.
  const last = await Promise.all(robots.map((r) => r.stopAtDecision()));
  const stats = await Promise.all(robots.map((r) => r.stats()));

  context = await launch();
  const page = await open(context, `${server.http}/`);

  await t.test('the fleet table shows each session as the DCM answered it', async () => {
    for (const [i, r] of robots.entries()) {
      const row = page.locator(`#fleet tr[data-session="${r.session}"]`);
      await row.waitFor({ timeout: 10000 });
      await until(`row ${r.session} at ${last[i].state_name}`,
        async () => (await row.locator('td.state').textContent()) === last[i].state_name);
      assert.equal(await row.locator('td.decision').textContent(), last[i].decision ?? '—');
      assert.deepEqual(await row.locator('td.enabled span.ev').allTextContents(), last[i].enabled);
      // The decisions the DCM counted for this session (its stats reply), and its missions.
      const fleet = await getJson(server, '/api/fleet');
      const s = fleet.sessions.find((x) => x.id === r.session);
      assert.ok(s, `session ${r.session} not in /api/fleet`);
      assert.equal(s.state, last[i].state_name);
      assert.equal(s.decision, last[i].decision);
      assert.equal(Number(await row.locator('td.missions').textContent()), s.missions);
      assert.equal(s.missions, r.missions, `session ${r.session}: /api/fleet's missions against the robot's own count`);
      assert.ok(stats[i].ok, JSON.stringify(stats[i]));
      assert.equal(stats[i].session.resets, r.missions + 1);
      const outcomes = await row.locator('td.outcomes .outcome').allTextContents();
      assert.deepEqual(outcomes, Object.entries(s.outcomes).map(([k, v]) => `${k} ${v}`));
      const events = await row.locator('td.last_events li .ev').allTextContents();
      assert.deepEqual(events, s.last_events.map((e) => e.event).reverse());
    }
    assert.equal(await page.locator('#fleet tbody tr').count(), robots.length);
  });

  await t.test('an event reported now reaches the table through the stream', async () => {
    const r = robots[0];
    const before = await getJson(server, '/api/fleet');
    const reply = await r.report(r.last.decision);
    const row = page.locator(`#fleet tr[data-session="${r.session}"]`);
    await until('the new state in the table', async () => (await row.locator('td.state').textContent()) === reply.state_name, 5000);
    const newest = await row.locator('td.last_events li .ev').first().textContent();
    assert.equal(newest, reply.event);
    assert.ok(await page.evaluate(() => window.musel.stats.updates) > 0, 'no stream update reached the page');
    assert.notEqual(before.time, (await getJson(server, '/api/fleet')).time);
  });

  await t.test('the plant graph highlights the robots\' states and dashes the disabled transitions', async () => {
    await page.locator('#plant svg').waitFor();
    const fleet = await getJson(server, '/api/fleet');
    const wanted = [...new Set(fleet.sessions.map((s) => `s-${plant.states.indexOf(s.state)}`))].sort();
    await until('the highlighted states', async () => {
      const ids = (await page.locator('#plant svg g.current').evaluateAll((gs) => gs.map((g) => g.id))).sort();
      return JSON.stringify(ids) === JSON.stringify(wanted);
    });
    const sup = await getJson(server, '/api/supervisor');
    const events = plant.events.map((e) => e.name);
    const dashed = new Set(sup.disabled.map(([s, e]) => `t-${plant.states.indexOf(s)}-${events.indexOf(e)}`));
    // The page fetches the supervisor after the drawing: wait for it to be applied.
    const shownIds = async () => (await page.locator('#plant svg g.disabled').evaluateAll((gs) => gs.map((g) => g.id))).sort();
    await until('the disabled transitions dashed', async () => JSON.stringify(await shownIds()) === JSON.stringify([...dashed].sort()));
    assert.deepEqual(new Set(await shownIds()), dashed);
    const style = await page.locator('#plant svg g.disabled path').first().evaluate((p) => getComputedStyle(p).strokeDasharray)
      .catch(() => 'none');
    if (dashed.size) assert.notEqual(style, 'none', 'a disabled transition is not dashed');
  });

  await t.test('the charts hold the points the API serves', async () => {
    const id = await getJson(server, '/api/identification');
    const perf = await getJson(server, '/api/performance');
    assert.ok(id.series.length > 0, '/api/identification has no series');
    assert.ok(perf.generations.some((g) => g.points.length), '/api/performance has no points');
    const close = (a, b) => a.length === b.length && a.every(([x, y], k) => x === b[k][0] && Math.abs(y - b[k][1]) <= 1e-12 * Math.max(1, Math.abs(y)));
    // The robots are still; the stream may still bring the last refetch: wait for it.
    await until('Figure 4 as the API serves it', async () => {
      const shown = await page.evaluate(() => window.musel.charts.identification.points());
      const api = await getJson(server, '/api/identification');
      return shown.length === api.series.filter((s) => s.points.length).length &&
        api.series.filter((s) => s.points.length).every((s, k) => close(shown[k].points, s.points));
    });
    await until('Figure 5 as the API serves it', async () => {
      const shown = await page.evaluate(() => window.musel.charts.performance.points());
      const api = (await getJson(server, '/api/performance')).generations.filter((g) => g.points.length);
      return shown.length === api.length && api.every((g, k) => close(shown[k].points, g.points));
    });
    const states = await page.locator('#identification-states tbody tr').count();
    assert.equal(states, Math.max(1, id.states.length));
  });

  await t.test('the redesign is on the timeline with its reason', async () => {
    const a = await getJson(server, '/api/adaptation');
    await until('every redesign on the timeline', async () => (await page.locator('#redesigns li[data-mission]').count()) === a.redesigns.length);
    const items = await page.locator('#redesigns li[data-mission]').evaluateAll((ls) => ls.map((l) => ({ mission: Number(l.dataset.mission), reason: l.querySelector('.reason').textContent })));
    assert.deepEqual(items, a.redesigns.map((r) => ({ mission: r.mission, reason: r.reason })));
    assert.equal(await page.locator('#timeline .mark').count(), a.redesigns.length);
    const sup = await getJson(server, '/api/supervisor');
    assert.ok(sup.generation >= 2, `the supervisor in force is generation ${sup.generation} after a redesign`);
    await until('the generation in the header', async () => (await page.textContent('#supervisor-generation')) === String(sup.generation));
  });

  await t.test('without an operator token the DCM refuses the operator panel', async () => {
    const cases = [
      ['supervisors-list', '/api/operator/supervisors'],
      ['adaptation-pause', '/api/operator/adaptation'],
      ['download-costs', '/api/operator/costs.csv'],
      ['download-policy', '/api/operator/policy.json'],
    ];
    for (const [button, endpoint] of cases) {
      const answer = page.waitForResponse((r) => new URL(r.url()).pathname === endpoint);
      await page.click(`#${button}`);
      const status = (await answer).status();
      assert.ok(status === 401 || status === 403, `${endpoint}: HTTP ${status}, expected 401 or 403`);
      await until(`the refusal of ${endpoint} shown`, async () => (await page.getAttribute('#operator-result', 'data-action')) === button &&
        (await page.getAttribute('#operator-result', 'data-status')) === String(status));
      assert.match(await page.textContent('#operator-result'), new RegExp(`Refused by the DCM: HTTP ${status}`));
    }
    const a = await getJson(server, '/api/adaptation');
    assert.equal(a.paused, false, 'a refused pause paused the adaptation');
  });

  await t.test('the page loads nothing from elsewhere and logs no error', async () => {
    assert.deepEqual(page.foreign, []);
    const errors = page.log.filter((l) => /^(error|pageerror)/.test(l) && !/status of 40[134]/.test(l));
    assert.deepEqual(errors, []);
    await page.screenshot({ path: path.join(out, 'live-view.png'), fullPage: true });
  });
});

test('with --auth the page needs a token and only an operator token operates', async (t) => {
  const tokens = { robot: 'robot-token-0123456789abcdef', viewer: 'viewer-token-0123456789abcdef', operator: 'operator-token-0123456789abcdef' };
  const auth = path.join(out, 'auth.yaml');
  fs.writeFileSync(auth, `musel-auth: 1\ntokens:\n  - {name: robot-1, role: robot, token: ${tokens.robot}}\n` +
    `  - {name: viewer, role: robot, token: ${tokens.viewer}}\n  - {name: alice, role: operator, token: ${tokens.operator}}\n`, { mode: 0o600 });
  const server = await serve(['--model', path.join(robotDir, 'plant.yaml'), '--costs',
    path.join(robotDir, 'costs.csv'), '--adapt', '--auth', auth], 'serve-auth');
  let context = null;
  t.after(async () => {
    if (context) await close(context);
    await stop(server);
  });
  context = await launch();

  await t.test('no token: the API answers 401 and the page asks for one', async () => {
    const page = await open(context, `${server.http}/`);
    await until('the token prompt', async () => /needs a token/.test(await page.textContent('#status')));
    // Whichever request the page makes first is refused, and none got data.
    const api = page.answers.filter((a) => a.url.startsWith('/api/'));
    assert.ok(api.some((a) => a.status === 401), JSON.stringify(page.answers));
    assert.ok(!api.some((a) => a.status === 200), JSON.stringify(page.answers));
    // The server refuses the fleet itself, not only the page's first request.
    assert.equal((await fetch(`${server.http}/api/fleet`)).status, 401);
    await page.close();
  });

  await t.test('a viewing token sees the fleet, and its operator requests get 403', async () => {
    const page = await open(context, `${server.http}/`, tokens.viewer);
    const r = new robot(await getJson(server, '/api/plant', tokens.viewer), 3);
    await r.connect(server.port, tokens.robot);
    await r.stopAtDecision();
    await page.locator(`#fleet tr[data-session="${r.session}"]`).waitFor({ timeout: 10000 });
    const answer = page.waitForResponse((x) => new URL(x.url()).pathname === '/api/operator/adaptation');
    await page.click('#adaptation-pause');
    assert.equal((await answer).status(), 403);
    await until('the refusal shown', async () => (await page.getAttribute('#operator-result', 'data-status')) === '403');
    r.close();
    await page.close();
  });

  await t.test('an operator token pauses and resumes the adaptation and downloads the costs', async () => {
    const page = await open(context, `${server.http}/`);
    // The token form, as an operator uses it.
    await page.fill('#token-input', tokens.operator);
    await page.click('#token-form button[type=submit]');
    const answer = page.waitForResponse((x) => new URL(x.url()).pathname === '/api/operator/adaptation');
    await page.click('#adaptation-pause');
    assert.equal((await answer).status(), 200);
    await until('the pause confirmed', async () => (await page.getAttribute('#operator-result', 'data-status')) === '200');
    assert.equal((await getJson(server, '/api/adaptation', tokens.operator)).paused, true);
    await page.click('#adaptation-resume');
    await until('the adaptation resumed', async () => (await getJson(server, '/api/adaptation', tokens.operator)).paused === false);
    const download = page.waitForEvent('download');
    await page.click('#download-costs');
    const file = path.join(out, 'costs-download.csv');
    await (await download).saveAs(file);
    const direct = await (await fetch(`${server.http}/api/operator/costs.csv`, { headers: { Authorization: `Bearer ${tokens.operator}` } })).text();
    assert.equal(fs.readFileSync(file, 'utf8'), direct);
    await page.close();
  });
});
