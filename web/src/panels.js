// The identification, performance, adaptation and arena panels: each renders one API reply.
import { el, setText, fmt, fmtTime } from './dom.js';
import { line_chart } from './charts.js';

function rows(tbody, items, cellsOf, empty) {
  if (!items.length) {
    tbody.replaceChildren(el('tr', null, el('td', { colspan: 9, class: 'empty', text: empty })));
    return;
  }
  tbody.replaceChildren(...items.map((item) => {
    const tr = el('tr');
    cellsOf(item).forEach((c, i) => tr.append(i === 0 ? el('th', { scope: 'row', text: c }) : (c instanceof Node ? el('td', null, c) : el('td', { text: c }))));
    return tr;
  }));
}

export class identification_panel {
  constructor() {
    this.chart = new line_chart(document.getElementById('chart-identification'), {
      label: 'Chosen π̃ entries against missions (Figure 4)', x: 'missions', y: 'π̃', digits: 4,
      empty: 'No identification points yet.',
    });
    this.states = document.querySelector('#identification-states tbody');
    this.unmodelled = document.querySelector('#unmodelled tbody');
  }

  render(id) {
    this.chart.set(id.series.map((s) => ({ label: `${s.state} · ${s.event}`, points: s.points })));
    const states = [...id.states].sort((a, b) => b.visits - a.visits);
    rows(this.states, states, (s) => [s.state, String(s.visits), fmt(s.accuracy)], 'No state visited yet.');
    rows(this.unmodelled, id.unmodelled, (u) => [u.state, u.event, String(u.count)], 'None: every reported event was in the model.');
  }
}

export class performance_panel {
  constructor() {
    this.chart = new line_chart(document.getElementById('chart-performance'), {
      label: 'Cumulative performance per supervisor generation (Figure 5)', x: 'mission',
      y: 'cumulative performance', digits: 3, empty: 'No mission finished yet.',
    });
    this.mu = document.getElementById('performance-mu');
  }

  render(perf, redesigns) {
    setText(this.mu, fmt(perf.mu_initial, 4));
    const markers = (redesigns || []).filter((r) => r.generation !== null && r.generation !== undefined)
      .map((r) => ({ x: r.mission, label: `gen ${r.generation}` }));
    this.chart.set(perf.generations.map((g) => ({ label: g.name ? `gen ${g.generation} (${g.name})` : `gen ${g.generation}`, points: g.points })), markers);
  }
}

export class adaptation_panel {
  constructor() {
    this.summary = document.getElementById('adaptation-summary');
    this.timeline = document.getElementById('timeline');
    this.list = document.getElementById('redesigns');
    this.drift = document.querySelector('#drift tbody');
    this.lastMission = 0;
  }

  render(a, missions) {
    if (!a.enabled) {
      setText(this.summary, 'Adaptation is off: start the DCM with musel serve --adapt to learn the costs and redesign.');
    } else {
      setText(this.summary, `Adaptation ${a.paused ? 'paused' : 'on'}; ${a.redesigns.length} redesign${a.redesigns.length === 1 ? '' : 's'}.`);
    }
    this.renderTimeline(a.redesigns, missions);
    this.list.replaceChildren(...a.redesigns.map((r) => el('li', { 'data-mission': r.mission },
      // The DCM stamps a redesign in whole UTC seconds: its time since the start may read
      // a fraction below zero, so the stamp itself is shown when there is one.
      el('strong', { text: `mission ${r.mission}` }), ` (${r.utc ?? fmtTime(r.time)}): `,
      r.generation === null || r.generation === undefined ? el('span', { class: 'error', text: 'failed, supervisor kept' }) : `generation ${r.generation}`,
      ' — ', el('span', { class: 'reason', text: r.reason }))));
    if (!a.redesigns.length) this.list.replaceChildren(el('li', { class: 'empty', text: 'No redesign yet.' }));
    const states = [...a.states].sort((x, y) => ratio(y) - ratio(x));
    rows(this.drift, states, (s) => [s.state, s.test ?? '—', fmt(s.statistic), fmt(s.threshold), meter(s)],
      a.enabled ? 'No state tested yet.' : 'Adaptation is off.');
  }

  renderTimeline(redesigns, missions) {
    const end = Math.max(1, missions || 0, ...redesigns.map((r) => r.mission));
    const ns = 'http://www.w3.org/2000/svg';
    const svg = document.createElementNS(ns, 'svg');
    svg.setAttribute('viewBox', '0 0 1000 60');
    svg.setAttribute('preserveAspectRatio', 'none');
    svg.setAttribute('aria-hidden', 'true');
    const line = document.createElementNS(ns, 'line');
    Object.entries({ x1: 10, x2: 990, y1: 40, y2: 40, class: 'axis' }).forEach(([k, v]) => line.setAttribute(k, v));
    svg.append(line);
    for (const r of redesigns) {
      const x = 10 + (980 * r.mission) / end;
      const g = document.createElementNS(ns, 'g');
      g.setAttribute('class', r.generation === null || r.generation === undefined ? 'mark failed' : 'mark');
      const tick = document.createElementNS(ns, 'line');
      Object.entries({ x1: x, x2: x, y1: 12, y2: 48 }).forEach(([k, v]) => tick.setAttribute(k, v));
      const title = document.createElementNS(ns, 'title');
      title.textContent = `mission ${r.mission}: ${r.reason}`;
      g.append(tick, title);
      svg.append(g);
    }
    const wrap = el('div', { class: 'timeline-axis' }, svg,
      el('span', { class: 'start', text: 'mission 0' }), el('span', { class: 'end', text: `mission ${end}` }));
    this.timeline.replaceChildren(wrap);
  }
}

function ratio(s) {
  return s.statistic === null || s.statistic === undefined || !s.threshold ? -1 : s.statistic / s.threshold;
}

function meter(s) {
  const r = ratio(s);
  if (r < 0) return '—';
  const bar = el('span', { class: r > 1 ? 'bar over' : 'bar' });
  bar.style.width = `${Math.min(100, r * 50)}%`;
  return el('span', { class: 'meter', title: `${fmt(r, 2)} of the threshold` }, bar, el('span', { class: 'meter-text', text: fmt(r, 2) }));
}

export class arena_view {
  constructor() {
    this.panel = document.getElementById('arena-panel');
    this.canvas = document.getElementById('arena');
    this.summary = document.getElementById('arena-summary');
  }

  render(arena) {
    this.panel.hidden = false;
    const c = this.canvas;
    const ctx = c.getContext('2d');
    const scale = Math.min(c.width / arena.width, c.height / arena.height);
    ctx.clearRect(0, 0, c.width, c.height);
    ctx.strokeStyle = '#1a1a1a';
    ctx.lineWidth = 2;
    ctx.strokeRect(1, 1, arena.width * scale - 2, arena.height * scale - 2);
    // y grows upwards in the arena, downwards on the canvas.
    const px = (x) => x * scale;
    const py = (y) => (arena.height - y) * scale;
    // The base (a grey disc) and the obstacles (rotated grey boxes), when the arena has them.
    ctx.fillStyle = '#d9d9d9';
    if (arena.base && typeof arena.base.x === 'number') {
      ctx.beginPath();
      ctx.arc(px(arena.base.x), py(arena.base.y), (arena.base.radius || 0) * scale, 0, 2 * Math.PI);
      ctx.fill();
    }
    for (const o of arena.obstacles || []) {
      if (typeof o.x !== 'number') continue;
      ctx.save();
      ctx.translate(px(o.x), py(o.y));
      ctx.rotate(-(o.angle || 0));
      ctx.fillStyle = '#7f7f7f';
      ctx.fillRect((-o.width / 2) * scale, (-o.height / 2) * scale, o.width * scale, o.height * scale);
      ctx.restore();
    }
    for (const u of arena.units || []) {
      if (typeof u.x !== 'number') continue;
      ctx.fillStyle = /pink/i.test(u.kind || u.colour || u.color || u.name || '') ? '#cc79a7' : '#0072b2';
      ctx.fillRect(px(u.x) - 5, py(u.y) - 5, 10, 10);
    }
    const enemies = Array.isArray(arena.enemy) ? arena.enemy : arena.enemy ? [arena.enemy] : [];
    for (const e of enemies) {
      if (typeof e.x !== 'number') continue;
      ctx.fillStyle = '#d55e00';
      ctx.beginPath();
      ctx.moveTo(px(e.x), py(e.y) - 8);
      ctx.lineTo(px(e.x) + 8, py(e.y) + 7);
      ctx.lineTo(px(e.x) - 8, py(e.y) + 7);
      ctx.closePath();
      ctx.fill();
    }
    ctx.font = '12px system-ui, sans-serif';
    // Where each robot was drawn, in canvas pixels, for the browser test to check the pixels.
    c.dataset.drawn = JSON.stringify((arena.robots || []).map((r) => ({ name: r.name, x: px(r.x), y: py(r.y) })));
    for (const r of arena.robots || []) {
      const x = px(r.x);
      const y = py(r.y);
      ctx.fillStyle = '#009e73';
      ctx.beginPath();
      ctx.arc(x, y, 7, 0, 2 * Math.PI);
      ctx.fill();
      ctx.strokeStyle = '#1a1a1a';
      ctx.beginPath();
      ctx.moveTo(x, y);
      ctx.lineTo(x + 12 * Math.cos(r.angle || 0), y - 12 * Math.sin(r.angle || 0));
      ctx.stroke();
      ctx.fillStyle = '#1a1a1a';
      ctx.fillText(r.name, x + 9, y - 9);
    }
    setText(this.summary, (arena.robots || []).map((r) => `${r.name} at (${fmt(r.x, 1)}, ${fmt(r.y, 1)})`).join('; ') || 'No robot reported a position yet.');
  }
}
