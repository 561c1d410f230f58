// Bundles the live view (src/) into exactly three files, index.html, app.js and app.css, in
// the folder given by --out; the C++ side embeds them into the musel binary (docs/live-view.md).
//   node build.mjs --modules <node_modules folder> --out <folder>
// Everything the page needs is inside the bundle: no CDN links, no web fonts.
import { createRequire } from 'node:module';
import { copyFileSync, mkdirSync, readdirSync, rmSync } from 'node:fs';
import path from 'node:path';
import { fileURLToPath } from 'node:url';

const here = path.dirname(fileURLToPath(import.meta.url));

function argument(name) {
  const i = process.argv.indexOf(name);
  if (i < 0 || i + 1 >= process.argv.length) {
    console.error(`build.mjs: missing ${name} <folder>; usage: node build.mjs --modules DIR --out DIR`);
    process.exit(2);
  }
  return path.resolve(process.argv[i + 1]);
}

const modules = argument('--modules');
const out = argument('--out');
const require = createRequire(path.join(modules, 'package.json'));
let esbuild;
try {
  esbuild = require('esbuild');
} catch (e) {
  console.error(`build.mjs: esbuild not found under ${modules} (run npm ci there first): ${e.message}`);
  process.exit(2);
}

mkdirSync(out, { recursive: true });
// Exactly the three files: a leftover from an older layout must not be embedded.
for (const f of readdirSync(out)) {
  if (!['index.html', 'app.js', 'app.css'].includes(f)) rmSync(path.join(out, f), { recursive: true });
}
try {
  await esbuild.build({
    entryPoints: [path.join(here, 'src', 'main.js')],
    outfile: path.join(out, 'app.js'),
    bundle: true,
    minify: true,
    format: 'iife',
    target: ['chrome100', 'firefox100', 'safari15'],
    nodePaths: [modules],
    legalComments: 'none',
    logLevel: 'warning',
  });
} catch (e) {
  // esbuild has printed the located errors (file:line:column) already.
  process.exit(1);
}
copyFileSync(path.join(here, 'src', 'index.html'), path.join(out, 'index.html'));
