// The plant as the server's Graphviz SVG (rendered once by the DCM): the states the robots
// are in highlighted, the transitions the supervisor in force disables dashed. The SVG's
// nodes are <g id="s-<state index>">, its edges <g id="t-<from index>-<event index>">.
import { el, setText } from './dom.js';

export class plant_graph {
  constructor(container, legend) {
    this.container = container;
    this.legend = legend;
    this.svg = null;
    this.plant = null;
    this.stateIndex = new Map();
    this.eventIndex = new Map();
    this.current = new Set();
    this.dashed = new Set();
  }

  setPlant(plant) {
    this.plant = plant;
    this.stateIndex = new Map(plant.states.map((s, i) => [s, i]));
    this.eventIndex = new Map(plant.events.map((e, i) => [e.name, i]));
  }

  /// Installs the SVG text: parsed, never run (scripts and event handler attributes dropped).
  setSvg(text) {
    const doc = new DOMParser().parseFromString(text, 'image/svg+xml');
    const svg = doc.documentElement;
    if (!svg || svg.nodeName !== 'svg' || doc.querySelector('parsererror')) {
      this.container.replaceChildren(el('p', { class: 'error', text: 'The plant graph is not valid SVG.' }));
      return;
    }
    for (const s of svg.querySelectorAll('script, foreignObject')) s.remove();
    for (const n of svg.querySelectorAll('*')) {
      for (const a of [...n.attributes]) if (a.name.startsWith('on')) n.removeAttribute(a.name);
    }
    svg.setAttribute('role', 'img');
    svg.setAttribute('aria-labelledby', 'plant-title');
    // Fit the panel: Graphviz gives a size in points; the viewBox keeps the proportions.
    svg.removeAttribute('width');
    svg.removeAttribute('height');
    this.svg = document.importNode(svg, true);
    this.container.replaceChildren(this.svg);
    this.current = new Set();
    this.dashed = new Set();
  }

  /// The DCM did not draw the plant (too many states): the reason instead of the graph.
  unavailable(message) {
    this.svg = null;
    this.container.replaceChildren(el('p', { class: 'empty', text: `No graph: ${message}` }));
  }

  node(stateName) {
    const i = this.stateIndex.get(stateName);
    return i === undefined || !this.svg ? null : this.svg.querySelector(`#s-${i}`);
  }

  /// fleet: the robots' current states (by name) get the class "current" and a title.
  highlight(fleet) {
    if (!this.svg) return;
    const where = new Map();
    for (const s of fleet.sessions) {
      if (!where.has(s.state)) where.set(s.state, []);
      where.get(s.state).push(s.robot || `session ${s.id}`);
    }
    const now = new Set();
    for (const [state, robots] of where) {
      const g = this.node(state);
      if (!g) continue;
      now.add(g);
      g.classList.add('current');
      g.setAttribute('data-robots', robots.join(', '));
    }
    for (const g of this.current) {
      if (!now.has(g)) {
        g.classList.remove('current');
        g.removeAttribute('data-robots');
      }
    }
    this.current = now;
    setText(this.legend.querySelector('.where'), where.size
      ? [...where].map(([state, robots]) => `${robots.join(', ')}: ${state}`).join('; ')
      : 'no robot connected');
  }

  /// disabled: the supervisor's [[state, event]...]; those edges get the class "disabled".
  dash(disabled) {
    if (!this.svg) return;
    const now = new Set();
    for (const [state, event] of disabled) {
      const s = this.stateIndex.get(state);
      const e = this.eventIndex.get(event);
      if (s === undefined || e === undefined) continue;
      const g = this.svg.querySelector(`#t-${s}-${e}`);
      if (!g) continue;
      now.add(g);
      g.classList.add('disabled');
    }
    for (const g of this.dashed) if (!now.has(g)) g.classList.remove('disabled');
    this.dashed = now;
    setText(this.legend.querySelector('.dashed-count'), String(now.size));
  }
}
