// Line charts over uPlot (small and fast for live series), each with its data as a table
// beside it (in a <details>) for screen readers and for anyone who wants the numbers.
import uPlot from 'uplot';
import { el, fmt } from './dom.js';

// Okabe and Ito's colour-blind safe palette, darkened where needed for contrast on white.
export const PALETTE = ['#0072b2', '#d55e00', '#009e73', '#cc79a7', '#8a6d00', '#56b4e9', '#000000',
  '#e69f00'];

export class line_chart {
  /// container: an element; options: {label, x, y, digits}
  constructor(container, options) {
    this.container = container;
    this.options = options;
    this.series = [];
    this.plot = null;
    this.key = '';
    this.area = el('div', { class: 'chart-area', role: 'img', 'aria-label': options.label });
    this.empty = el('p', { class: 'empty', text: options.empty || 'No points yet.' });
    this.tableBody = el('tbody');
    this.tableHead = el('tr');
    const details = this.details = el('details', { class: 'chart-data' },
      el('summary', { text: `${options.label}: the points as a table` }),
      el('table', null, el('thead', null, this.tableHead), this.tableBody));
    container.replaceChildren(this.empty, this.area, details);
    // The table is built only while it is open: a long series would cost every update.
    details.addEventListener('toggle', () => this.fillTable(this.series));
    this.markers = [];
    new ResizeObserver(() => this.resize()).observe(container);
  }

  width() {
    return Math.max(280, Math.floor(this.container.clientWidth || 600));
  }

  resize() {
    if (this.plot) this.plot.setSize({ width: this.width(), height: this.options.height || 260 });
  }

  /// series: [{label, points: [[x, y]...]}]; markers: [{x, label}] drawn as vertical lines.
  set(series, markers = []) {
    const key = JSON.stringify([series, markers]);
    if (key === this.key) return;
    this.key = key;
    this.series = series;
    this.markers = markers;
    const nonEmpty = series.filter((s) => s.points.length);
    this.empty.hidden = nonEmpty.length > 0;
    this.area.hidden = nonEmpty.length === 0;
    this.fillTable(series);
    if (!nonEmpty.length) {
      if (this.plot) this.plot.destroy();
      this.plot = null;
      return;
    }
    const tables = nonEmpty.map((s) => [s.points.map((p) => p[0]), s.points.map((p) => p[1])]);
    const data = tables.length === 1 ? tables[0] : uPlot.join(tables);
    const labels = nonEmpty.map((s) => s.label).join('\u0000');
    if (this.plot && this.plotLabels === labels) {
      this.plot.setData(data);
      return;
    }
    if (this.plot) this.plot.destroy();
    this.plotLabels = labels;
    const digits = this.options.digits ?? 3;
    const self = this;
    this.plot = new uPlot({
      width: this.width(),
      height: this.options.height || 260,
      scales: { x: { time: false } },
      axes: [
        { label: this.options.x, stroke: '#1a1a1a', grid: { stroke: '#e4e4e4' } },
        { label: this.options.y, stroke: '#1a1a1a', grid: { stroke: '#e4e4e4' }, size: 64 },
      ],
      series: [
        { label: this.options.x, value: (u, v) => (v === null ? '—' : String(v)) },
        ...nonEmpty.map((s, i) => ({
          label: s.label,
          stroke: PALETTE[i % PALETTE.length],
          width: 2,
          spanGaps: true,
          points: { show: s.points.length < 60 },
          value: (u, v) => fmt(v, digits),
        })),
      ],
      hooks: {
        draw: [(u) => self.drawMarkers(u)],
      },
    }, data, this.area);
  }

  drawMarkers(u) {
    if (!this.markers.length) return;
    const { ctx } = u;
    const { top, height } = u.bbox;
    ctx.save();
    ctx.strokeStyle = '#6b2c91';
    ctx.fillStyle = '#6b2c91';
    ctx.lineWidth = 2 * devicePixelRatio;
    ctx.setLineDash([6 * devicePixelRatio, 4 * devicePixelRatio]);
    ctx.font = `${12 * devicePixelRatio}px system-ui, sans-serif`;
    for (const m of this.markers) {
      const x = Math.round(u.valToPos(m.x, 'x', true));
      if (x < u.bbox.left || x > u.bbox.left + u.bbox.width) continue;
      ctx.beginPath();
      ctx.moveTo(x, top);
      ctx.lineTo(x, top + height);
      ctx.stroke();
      ctx.fillText(m.label, x + 4 * devicePixelRatio, top + 14 * devicePixelRatio);
    }
    ctx.restore();
  }

  fillTable(series) {
    if (!this.details.open) {
      this.tableBody.replaceChildren();
      return;
    }
    this.tableHead.replaceChildren(el('th', { scope: 'col', text: 'series' }),
      el('th', { scope: 'col', text: this.options.x }), el('th', { scope: 'col', text: this.options.y }));
    const rows = [];
    for (const s of series) {
      for (const [x, y] of s.points) {
        rows.push(el('tr', null, el('td', { text: s.label }), el('td', { text: String(x) }),
          el('td', { text: fmt(y, this.options.digits ?? 3) })));
      }
    }
    this.tableBody.replaceChildren(...rows);
  }

  /// What the chart holds, for the tests: per series its label and [x, y] points, read back
  /// from uPlot's aligned data (gaps dropped).
  points() {
    if (!this.plot) return [];
    const d = this.plot.data;
    return this.plot.series.slice(1).map((s, i) => ({
      label: s.label,
      points: d[0].map((x, j) => [x, d[i + 1][j]]).filter((p) => p[1] !== null && p[1] !== undefined),
    }));
  }
}
