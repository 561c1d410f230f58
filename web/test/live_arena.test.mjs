// The live view's arena canvas in a real browser (issue 14): a DCM with the view and the
// shipped arena (tests/web_arena_server.cpp), three simulated robots that send their pose with
// their events (docs/protocol.md, "pose"), the page opened in Debian's Chromium, and the
// canvas checked where the test put each robot: the page's record of where it drew them
// (data-drawn) against positions computed here from the arena's size, and the canvas's pixels
// there (the robot's green) and where a robot left (no longer green).
//
//   node web/test/live_arena.test.mjs --server BIN --source DIR --modules NODE_MODULES --out DIR
//
// Exit 77 (ctest: skipped) when Chromium is absent, except under CI, where that fails.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { spawn } from 'node:child_process';
import fs from 'node:fs';
import path from 'node:path';
import { robot } from './robots.mjs';
import { argumentsOf, chromiumOrSkip, launchBrowser, closeBrowser, reaped, until } from './browser.mjs';

const argument = argumentsOf('node live_arena.test.mjs --server BIN --source DIR --modules NODE_MODULES --out DIR');
const serverBin = path.resolve(argument('--server'));
const source = path.resolve(argument('--source'));
const modules = path.resolve(argument('--modules'));
const out = path.resolve(argument('--out'));
const chromiumPath = argument('--chromium', process.env.MUSEL_CHROMIUM || '/usr/bin/chromium');
const robotDir = path.join(source, 'examples', 'robot');
const chromium = chromiumOrSkip('live_arena', chromiumPath, modules);

fs.rmSync(out, { recursive: true, force: true });
fs.mkdirSync(out, { recursive: true });

// Whatever failed, no server outlives the tests.
const children = reaped();

/// Starts web_arena_server; resolves to {child, port, http} from its first line.
function serve() {
  return new Promise((resolve, reject) => {
    const errFile = path.join(out, 'server.stderr');
    const err = fs.openSync(errFile, 'w');
    const child = spawn(serverBin, [path.join(robotDir, 'plant.yaml'), path.join(robotDir, 'costs.csv'),
      path.join(robotDir, 'arena.yaml')], { stdio: ['pipe', 'pipe', err] });
    children.push(child);
    const stderr = () => fs.readFileSync(errFile, 'utf8');
    const timer = setTimeout(() => reject(new Error(`web_arena_server did not start within 20 s: ${stderr()}`)), 20000);
    let buf = '';
    child.stdout.setEncoding('utf8');
    child.stdout.on('data', (d) => {
      buf += d;
      const nl = buf.indexOf('\n');
      if (nl < 0 || child.started) return;
      child.started = true;
      clearTimeout(timer);
      const j = JSON.parse(buf.slice(0, nl));
      resolve({ child, port: j.port, http: j.http });
    });
    child.on('exit', (code) => {
      if (!child.started) {
        clearTimeout(timer);
        reject(new Error(`web_arena_server exited with ${code}: ${stderr()}`));
      }
    });
  });
}

async function getJson(server, p) {
  const r = await fetch(server.http + p);
  const text = await r.text();
  assert.equal(r.status, 200, `GET ${p}: HTTP ${r.status}: ${text}`);
  return JSON.parse(text);
}

/// One event reported with `pose` (a new mission first when the walk has nothing to report).
async function moveTo(r, pose) {
  let p = r.step(pose);
  if (!p) {
    await r.reset();
    p = r.step(pose);
  }
  assert.ok(p, `robot ${r.seed} has no event to report at its initial state`);
  await p;
}

/// What the page says it drew, by robot name: {name: {x, y}} in canvas pixels.
async function drawn(page) {
  const text = await page.getAttribute('#arena', 'data-drawn');
  return text ? Object.fromEntries(JSON.parse(text).map((d) => [d.name, d])) : {};
}

/// The canvas's pixel [r, g, b, a] at (x, y).
function pixel(page, x, y) {
  return page.evaluate(([px, py]) => [...document.getElementById('arena').getContext('2d')
    .getImageData(Math.round(px), Math.round(py), 1, 1).data], [x, y]);
}

// The page's robot green (#009e73), within antialiasing's reach.
const isGreen = ([r, g, b, a]) => a > 200 && Math.abs(r - 0x00) < 40 && Math.abs(g - 0x9e) < 40 && Math.abs(b - 0x73) < 40;

test('the arena canvas draws the robots at the poses they reported', async (t) => {
  const server = await serve();
  const robots = [];
  let context = null;
  t.after(async () => {
    if (context) await closeBrowser(context);
    for (const r of robots) r.close();
    server.child.stdin.end();
  });
  const plant = await getJson(server, '/api/plant');
  const geometry = await getJson(server, '/api/arena');
  assert.deepEqual(geometry.robots, [], 'no robot has reported a pose yet');

  // Three robots in open floor of the shipped arena (cm, radians), away from walls and units.
  const poses = [{ x: 250, y: 300, angle: 0 }, { x: 500, y: 600, angle: Math.PI / 2 }, { x: 800, y: 250, angle: Math.PI }];
  for (let k = 0; k < poses.length; ++k) {
    const r = new robot(plant, k + 1);
    robots.push(r);
    await r.connect(server.port);
    await r.reset();
    await moveTo(r, poses[k]);
  }
  // The names the DCM gives them (the fleet's), by session.
  const served = await getJson(server, '/api/arena');
  const names = new Map(served.robots.map((r) => [r.session, r.name]));
  assert.equal(names.size, 3, `the arena serves three robots: ${JSON.stringify(served.robots)}`);

  // Where the page must draw: the canvas's size and the arena's, computed here, y downwards.
  context = await launchBrowser(chromium, chromiumPath);
  const page = context.pages()[0] || await context.newPage();
  const errors = [];
  page.on('pageerror', (e) => errors.push(e.message));
  await page.goto(`${server.http}/`);
  const size = await until('the arena panel', async () => (await page.isVisible('#arena-panel'))
    && page.evaluate(() => ({ w: document.getElementById('arena').width, h: document.getElementById('arena').height })));
  const scale = Math.min(size.w / geometry.width, size.h / geometry.height);
  const at = (pose) => ({ x: pose.x * scale, y: (geometry.height - pose.y) * scale });
  // A point inside the robot's disc but off its heading line (drawn from the centre).
  const body = (pose) => {
    const c = at(pose);
    return { x: c.x - 4 * Math.cos(pose.angle), y: c.y + 4 * Math.sin(pose.angle) };
  };
  const nameOf = (k) => names.get(robots[k].session);
  const near = (d, p) => d && Math.abs(d.x - p.x) < 0.01 && Math.abs(d.y - p.y) < 0.01;

  await t.test('each robot is drawn at its pose, in green', async () => {
    await until('the three robots drawn at their poses', async () => {
      const d = await drawn(page);
      return poses.every((p, k) => near(d[nameOf(k)], at(p)));
    });
    for (let k = 0; k < poses.length; ++k) {
      const b = body(poses[k]);
      const rgba = await pixel(page, b.x, b.y);
      assert.ok(isGreen(rgba), `robot ${nameOf(k)} at (${b.x}, ${b.y}): pixel ${rgba} is not the robots' green`);
    }
    // Nothing green where no robot is (40 px below the first one).
    const empty = at({ x: poses[0].x, y: poses[0].y - 40 / scale });
    assert.ok(!isGreen(await pixel(page, empty.x, empty.y)), 'green where no robot is');
    const summary = await page.textContent('#arena-summary');
    for (let k = 0; k < poses.length; ++k) {
      assert.ok(summary.includes(`${nameOf(k)} at (${poses[k].x.toFixed(1)}, ${poses[k].y.toFixed(1)})`), summary);
    }
  });

  await t.test('a robot that reports a new pose moves on the canvas', async () => {
    const from = poses[0];
    const to = { x: 700, y: 150, angle: -Math.PI / 2 };
    await moveTo(robots[0], to);
    await until('the first robot drawn at its new pose', async () => near((await drawn(page))[nameOf(0)], at(to)));
    const b = body(to);
    assert.ok(isGreen(await pixel(page, b.x, b.y)), 'the moved robot is not green at its new pose');
    const old = body(from);
    assert.ok(!isGreen(await pixel(page, old.x, old.y)), 'the moved robot is still drawn where it was');
    poses[0] = to;
  });

  await t.test('a robot that disconnects leaves the canvas', async () => {
    robots[2].close();
    // Another robot's event makes the fleet change for sure (the stream coalesces).
    await moveTo(robots[1], poses[1]);
    await until('two robots drawn', async () => {
      const d = await drawn(page);
      return Object.keys(d).length === 2 && !d[nameOf(2)];
    });
    const b = body(poses[2]);
    assert.ok(!isGreen(await pixel(page, b.x, b.y)), 'the closed session is still drawn');
    await page.locator('#arena-panel').screenshot({ path: path.join(out, 'live-arena.png') });
    assert.deepEqual(errors, [], 'the page threw');
  });
});
