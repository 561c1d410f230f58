// What the browser tests share (live_view.test.mjs, live_arena.test.mjs): their command line,
// the skip when Chromium is absent, Debian's Chromium through playwright-core, and waiting for a
// condition (the tests wait for what the page shows, never for a time).
import { after } from 'node:test';
import { createRequire } from 'node:module';
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';

/// A reader of `--name value` arguments; a missing one without a fallback prints `usage`, exit 2.
export function argumentsOf(usage) {
  return (name, fallback) => {
    const i = process.argv.indexOf(name);
    if (i >= 0 && i + 1 < process.argv.length) return process.argv[i + 1];
    if (fallback !== undefined) return fallback;
    console.error(`missing ${name}; usage: ${usage}`);
    process.exit(2);
  };
}

/// playwright-core's chromium from `modules`, or exit 77 (ctest: skipped) when there is no
/// Chromium at `chromiumPath`; under CI that fails instead.
export function chromiumOrSkip(test, chromiumPath, modules) {
  if (!fs.existsSync(chromiumPath)) {
    const why = `no Chromium at ${chromiumPath} (Debian: apt-get install chromium, or scripts/setup.sh)`;
    if (process.env.CI) {
      console.error(`${test}: ${why}: the browser tests cannot run, and under CI that fails`);
      process.exit(1);
    }
    console.log(`${test}: SKIPPED: ${why}`);
    process.exit(77);
  }
  return createRequire(path.join(modules, 'package.json'))('playwright-core').chromium;
}

/// A headless Chromium with a profile of its own (removed by closeBrowser), started as this
/// machine's closed network needs (no background connections).
export async function launchBrowser(chromium, chromiumPath) {
  const profile = fs.mkdtempSync(path.join(os.tmpdir(), 'musel-chromium-'));
  const context = await chromium.launchPersistentContext(profile, {
    executablePath: chromiumPath,
    headless: true,
    args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
      '--disable-background-networking', '--disable-component-update', '--disable-sync'],
    viewport: { width: 1400, height: 1000 },
  });
  context.profile = profile;
  return context;
}

export async function closeBrowser(context) {
  await context.close();
  fs.rmSync(context.profile, { recursive: true, force: true });
}

/// Resolves to f()'s first truthy answer, polled every 100 ms; after `ms` it throws, naming
/// `what` and the last error.
export async function until(what, f, ms = 10000) {
  const end = Date.now() + ms;
  let last;
  for (;;) {
    try {
      last = await f();
      if (last) return last;
    } catch (e) {
      last = e;
    }
    if (Date.now() > end) throw new Error(`timed out after ${ms} ms waiting for ${what}${last instanceof Error ? `: ${last.message}` : ''}`);
    await new Promise((r) => setTimeout(r, 100));
  }
}

/// The child processes the tests start: killed when the tests end, whatever failed (an open
/// pipe would keep node waiting), and when node exits.
export function reaped() {
  const children = [];
  const reap = () => {
    for (const c of children) if (c.exitCode === null) c.kill('SIGKILL');
  };
  process.on('exit', reap);
  after(reap);
  return children;
}
