// The live view of the musel DCM (docs/live-view.md): reads the JSON API once, then follows
// the live stream and refetches what each update says changed. Rendering is batched per
// animation frame.
import 'uplot/dist/uPlot.min.css';
import './app.css';
import { api, apiText, openStream, api_error } from './api.js';
import { inFrame, setText, fmt } from './dom.js';
import { fleet_table } from './fleet.js';
import { plant_graph } from './graph.js';
import { identification_panel, performance_panel, adaptation_panel, arena_view } from './panels.js';
import { operator_panel } from './operator.js';

const status = document.getElementById('status');
const streamState = document.getElementById('stream-state');
const fleet = new fleet_table(document.querySelector('#fleet tbody'), document.getElementById('fleet-summary'));
const graph = new plant_graph(document.getElementById('plant'), document.getElementById('plant-legend'));
const identification = new identification_panel();
const perfPanel = new performance_panel();
const adaptation = new adaptation_panel();
const arena = new arena_view();

// What the page holds of the API, and counts the tests and the benchmark read.
const state = { fleet: null, plant: null, supervisor: null, identification: null, performance: null,
  adaptation: null, arena: null };
const stats = { updates: 0, renders: 0, renderMs: 0, renderMsMax: 0, graphMs: 0, lastSeq: null, refused: [] };

function missionsDone() {
  return state.fleet ? state.fleet.sessions.reduce((n, s) => n + (s.missions || 0), 0) : 0;
}

const renderers = {
  fleet: () => {
    const t0 = performance.now();
    fleet.render(state.fleet);
    const t1 = performance.now();
    graph.highlight(state.fleet);
    const ms = performance.now() - t0;
    stats.graphMs += performance.now() - t1;
    stats.renders++;
    stats.renderMs += ms;
    stats.renderMsMax = Math.max(stats.renderMsMax, ms);
  },
  supervisor: () => {
    const s = state.supervisor;
    setText(document.getElementById('supervisor-name'), s.name ?? 'none (the open plant)');
    setText(document.getElementById('supervisor-generation'), String(s.generation));
    setText(document.getElementById('mu-initial'), fmt(s.mu_initial, 4));
    graph.dash(s.disabled || []);
  },
  identification: () => identification.render(state.identification),
  performance: () => perfPanel.render(state.performance, state.adaptation ? state.adaptation.redesigns : []),
  adaptation: () => {
    adaptation.render(state.adaptation, Math.max(missionsDone(), ...perfMissions()));
    if (state.performance) renderers.performance();
  },
  arena: () => arena.render(state.arena),
};

function perfMissions() {
  if (!state.performance) return [0];
  return state.performance.generations.map((g) => (g.points.length ? g.points[g.points.length - 1][0] : 0));
}

const paths = {
  fleet: '/api/fleet',
  supervisor: '/api/supervisor',
  identification: '/api/identification',
  performance: '/api/performance',
  adaptation: '/api/adaptation',
  arena: '/api/arena',
};

// One request in flight per resource; a change announced meanwhile refetches once after it.
const inflight = new Map();
const again = new Set();
let arenaAbsent = false;

async function refresh(what) {
  if (what === 'arena' && arenaAbsent) return;
  if (!paths[what]) return;
  if (inflight.has(what)) {
    again.add(what);
    return;
  }
  const p = (async () => {
    try {
      state[what] = await api(paths[what]);
      inFrame(what, renderers[what]);
    } catch (err) {
      if (what === 'arena' && err instanceof api_error && err.status === 404) {
        arenaAbsent = true; // Not a `paper --live` run: no arena to draw.
        return;
      }
      report(err);
    }
  })();
  inflight.set(what, p);
  await p;
  inflight.delete(what);
  if (again.delete(what)) refresh(what);
}

function report(err) {
  if (err instanceof api_error) {
    stats.refused.push({ path: err.path, status: err.status });
    if (err.status === 401) {
      setText(status, 'The DCM needs a token (started with --auth): enter it in the operator panel\'s token form.');
      document.getElementById('token-input').focus();
      return;
    }
  }
  setText(status, err.message);
}

async function loadPlant() {
  try {
    state.plant = await api('/api/plant');
    graph.setPlant(state.plant);
    graph.setSvg(await apiText('/api/plant.svg'));
    if (state.fleet) inFrame('fleet', renderers.fleet);
    if (state.supervisor) inFrame('supervisor', renderers.supervisor);
  } catch (err) {
    // A plant too large to draw (409) says so in the panel; the other panels go on.
    if (err instanceof api_error && err.path === '/api/plant.svg') graph.unavailable(err.serverMessage || err.message);
    else report(err);
  }
}

let stream = null;

async function start() {
  if (stream) stream.stop();
  setText(status, '');
  await loadPlant();
  await Promise.all(Object.keys(paths).map(refresh));
  stream = openStream((u) => {
    stats.updates++;
    stats.lastSeq = u.seq;
    if (u.fleet) {
      state.fleet = u.fleet;
      inFrame('fleet', renderers.fleet);
    }
    for (const what of u.changed || []) {
      if (what === 'fleet' && u.fleet) continue;
      if (what === 'plant') loadPlant();
      else refresh(what);
    }
  }, (s, err) => {
    setText(streamState, s === 'open' ? 'live' : s === 'refused' ? `refused (HTTP ${err.status})` : 'reconnecting');
    streamState.dataset.state = s;
    if (s === 'refused') report(err);
  });
}

new operator_panel(start);
// For the browser tests and the benchmark: the charts' data, the counts, the state held.
window.musel = { state, stats, charts: { identification: identification.chart, performance: perfPanel.chart } };
start();
