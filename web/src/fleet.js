// The fleet table: one row per session, updated in place (only the cells that changed), rows
// added and removed as sessions open and close.
import { el, setText, fmtTime } from './dom.js';

const COLUMNS = ['robot', 'state', 'supervisor_state', 'decision', 'enabled', 'last_events',
  'missions', 'outcomes'];

export class fleet_table {
  constructor(tbody, summary) {
    this.tbody = tbody;
    this.summary = summary;
    this.rows = new Map(); // session id -> {tr, cells}
    this.last = null;
    // Fifty busy robots change nearly every cell at every update, and the browser's layout of
    // those changes was most of a render; only a few rows fit the table's scroll box, so the
    // others keep their session's latest data and are filled when they come into view.
    this.byRow = new WeakMap(); // tr -> row
    this.watch = typeof IntersectionObserver === 'function'
      ? new IntersectionObserver((entries) => {
        for (const e of entries) {
          const r = this.byRow.get(e.target);
          if (!r) continue;
          r.visible = e.isIntersecting;
          if (r.visible && r.due) {
            this.fill(r, r.due);
            r.due = null;
          }
        }
      }, { rootMargin: '200px 0px' })
      : null;
  }

  row(id) {
    let r = this.rows.get(id);
    if (r) return r;
    const cells = {};
    const tr = el('tr', { 'data-session': id });
    for (const c of COLUMNS) {
      cells[c] = el(c === 'robot' ? 'th' : 'td', c === 'robot' ? { scope: 'row', class: c } : { class: c });
      tr.append(cells[c]);
    }
    // Visible until the observer says otherwise: a new row is filled at once.
    r = { tr, cells, key: {}, visible: true, due: null };
    this.rows.set(id, r);
    this.byRow.set(tr, r);
    if (this.watch) this.watch.observe(tr);
    return r;
  }

  render(fleet) {
    this.last = fleet;
    const seen = new Set();
    const sessions = [...fleet.sessions].sort((a, b) => a.id - b.id);
    let before = this.tbody.firstChild;
    for (const s of sessions) {
      seen.add(s.id);
      const r = this.row(s.id);
      if (r.tr !== before) this.tbody.insertBefore(r.tr, before);
      else before = before.nextSibling;
      if (r.visible) this.fill(r, s);
      else r.due = s;
    }
    for (const [id, r] of this.rows) {
      if (!seen.has(id)) {
        if (this.watch) this.watch.unobserve(r.tr);
        r.tr.remove();
        this.rows.delete(id);
      }
    }
    setText(this.summary, `${sessions.length} session${sessions.length === 1 ? '' : 's'} at ${fmtTime(fleet.time)}`);
  }

  fill(r, s) {
    const c = r.cells;
    setText(c.robot, s.robot || `session ${s.id}`);
    setText(c.state, s.state ?? '—');
    setText(c.supervisor_state, s.supervisor_state === null || s.supervisor_state === undefined ? '—' : String(s.supervisor_state));
    setText(c.decision, s.decision ?? '—');
    c.decision.classList.toggle('none', !s.decision);
    // Enabled, with what the supervisor disables there struck through.
    const enabledKey = JSON.stringify([s.enabled, s.disabled]);
    if (r.key.enabled !== enabledKey) {
      r.key.enabled = enabledKey;
      c.enabled.replaceChildren(
        ...(s.enabled || []).map((e) => el('span', { class: e === s.decision ? 'ev chosen' : 'ev', text: e })),
        ...(s.disabled || []).map((e) => el('del', { class: 'ev', title: 'disabled by the supervisor', text: e })));
      if (!c.enabled.firstChild) c.enabled.textContent = '—';
    }
    // The last events and the outcomes change at every event of a busy robot: their nodes
    // are kept and only their texts set, so a render creates no nodes in steady state.
    const events = s.last_events || [];
    if (!r.events) {
      r.events = el('ol', { class: 'events' });
      c.last_events.replaceChildren(r.events);
    }
    const items = r.events.children;
    while (items.length < events.length) {
      r.events.append(el('li', null, el('span', { class: 'ev' }), ' ', el('time')));
    }
    while (items.length > events.length) r.events.lastChild.remove();
    // Newest first on screen; the API sends newest last.
    for (let k = 0; k < events.length; ++k) {
      const e = events[events.length - 1 - k];
      setText(items[k].firstChild, e.event);
      setText(items[k].lastChild, fmtTime(e.time));
    }
    setText(c.missions, String(s.missions ?? 0));
    const outcomes = Object.entries(s.outcomes || {});
    if (!r.outcomes || outcomes.length !== r.outcomes.size || outcomes.some(([k]) => !r.outcomes.has(k))) {
      r.outcomes = new Map(outcomes.map(([k]) => [k, el('span', { class: 'outcome', 'data-outcome': k })]));
      c.outcomes.replaceChildren(...r.outcomes.values());
      if (!outcomes.length) c.outcomes.textContent = '—';
    }
    for (const [k, v] of outcomes) setText(r.outcomes.get(k), `${k} ${v}`);
  }
}
