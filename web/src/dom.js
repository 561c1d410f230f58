// Small DOM helpers: element creation, text set only when it changes, and one batch of DOM
// writes per animation frame (the stream may bring ten updates a second for fifty robots).

export function el(tag, attrs, ...children) {
  const e = document.createElement(tag);
  if (attrs) {
    for (const [k, v] of Object.entries(attrs)) {
      if (v === undefined || v === null || v === false) continue;
      if (k === 'class') e.className = v;
      else if (k === 'text') e.textContent = v;
      else e.setAttribute(k, v === true ? '' : String(v));
    }
  }
  for (const c of children) if (c !== null && c !== undefined) e.append(c);
  return e;
}

/// Sets a node's text only when it differs: no layout work for the unchanged cells.
export function setText(node, text) {
  if (node.textContent !== text) node.textContent = text;
}

const pending = new Map();
let frame = 0;

function flush() {
  frame = 0;
  const jobs = [...pending.values()];
  pending.clear();
  for (const job of jobs) {
    try {
      job();
    } catch (err) {
      console.error('musel: render failed', err);
    }
  }
}

/// Runs `job` in the next animation frame; a later call with the same key replaces it, so a
/// panel renders once per frame however many updates came in.
export function inFrame(key, job) {
  pending.set(key, job);
  if (!frame) {
    // A hidden tab gets no animation frames: fall back to a timer there.
    frame = document.hidden ? setTimeout(flush, 100) : requestAnimationFrame(flush);
  }
}

export function fmt(x, digits = 3) {
  if (x === null || x === undefined || Number.isNaN(x)) return '—';
  return Number(x).toFixed(digits);
}

/// Seconds since the DCM started, as the page shows them.
export function fmtTime(t) {
  if (t === null || t === undefined) return '—';
  return `${Number(t).toFixed(2)} s`;
}
