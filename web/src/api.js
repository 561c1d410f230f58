// The page's side of the DCM's HTTP API (docs/protocol.md, "HTTP API"): JSON requests with the
// token as a bearer header, and the live stream read with fetch() streaming, since EventSource
// cannot send an Authorization header.

const TOKEN_KEY = 'musel.token';
// Where the token lives when sessionStorage refuses it (a private window).
let memoryToken = '';

export function token() {
  try {
    return sessionStorage.getItem(TOKEN_KEY) || memoryToken;
  } catch {
    return memoryToken;
  }
}

export function setToken(value) {
  try {
    if (value) sessionStorage.setItem(TOKEN_KEY, value);
    else sessionStorage.removeItem(TOKEN_KEY);
  } catch {
    // Storage refused (private mode): the token lasts for this page only.
  }
  memoryToken = value;
}

function headers(extra) {
  const h = { Accept: 'application/json', ...extra };
  const t = token();
  if (t) h.Authorization = `Bearer ${t}`;
  return h;
}

/// An error the server answered with: `status` the HTTP status, `message` its {"error"} text.
export class api_error extends Error {
  constructor(path, status, message) {
    super(`${path}: HTTP ${status}${message ? `: ${message}` : ''}`);
    this.path = path;
    this.status = status;
    this.serverMessage = message;
  }
}

async function errorOf(path, r) {
  let message = r.statusText;
  try {
    const j = await r.json();
    if (j && typeof j.error === 'string') message = j.error;
  } catch {
    // Not JSON: keep the status text.
  }
  return new api_error(path, r.status, message);
}

/// GET (or, with a body, POST) a JSON endpoint; throws api_error on any non-2xx answer.
export async function api(path, body) {
  const init = { headers: headers(body === undefined ? {} : { 'Content-Type': 'application/json' }) };
  if (body !== undefined) {
    init.method = 'POST';
    init.body = JSON.stringify(body);
  }
  const r = await fetch(path, init);
  if (!r.ok) throw await errorOf(path, r);
  return r.json();
}

/// GET an endpoint as text (the plant's SVG) or as a Blob (downloads).
export async function apiText(path) {
  const r = await fetch(path, { headers: headers({ Accept: '*/*' }) });
  if (!r.ok) throw await errorOf(path, r);
  return r.text();
}

export async function apiBlob(path) {
  const r = await fetch(path, { headers: headers({ Accept: '*/*' }) });
  if (!r.ok) throw await errorOf(path, r);
  return r.blob();
}

/// Parses a Server-Sent Events byte stream: calls onEvent(name, data) for every event with
/// data; comments (the heartbeat) only prove the connection lives (onBeat).
export class sse_parser {
  constructor(onEvent, onBeat) {
    this.onEvent = onEvent;
    this.onBeat = onBeat || (() => {});
    this.buffer = '';
    this.afterCR = false;
    this.name = '';
    this.data = [];
  }

  push(text) {
    if (!text) return;
    // A CRLF may be cut between two chunks: the LF after a line that ended in CR is skipped.
    if (this.afterCR && text.startsWith('\n')) text = text.slice(1);
    this.afterCR = false;
    this.buffer += text;
    let nl;
    while ((nl = this.buffer.search(/\r\n|\r|\n/)) >= 0) {
      const len = this.buffer.startsWith('\r\n', nl) ? 2 : 1;
      const line = this.buffer.slice(0, nl);
      this.afterCR = len === 1 && this.buffer[nl] === '\r' && nl + 1 === this.buffer.length;
      this.buffer = this.buffer.slice(nl + len);
      this.line(line);
    }
  }

  line(line) {
    if (line === '') {
      if (this.data.length) this.onEvent(this.name || 'message', this.data.join('\n'));
      this.name = '';
      this.data = [];
      return;
    }
    if (line.startsWith(':')) {
      this.onBeat();
      return;
    }
    const colon = line.indexOf(':');
    const field = colon < 0 ? line : line.slice(0, colon);
    let value = colon < 0 ? '' : line.slice(colon + 1);
    if (value.startsWith(' ')) value = value.slice(1);
    if (field === 'event') this.name = value;
    else if (field === 'data') this.data.push(value);
  }
}

/// Reads /api/stream until stopped, reconnecting after a failure (1 s, then up to 10 s).
/// onUpdate gets each `update` event's parsed data; onState('open' | 'closed' | 'refused',
/// detail) tells the page what the connection does.
export function openStream(onUpdate, onState) {
  let stopped = false;
  let controller = null;
  let delay = 1000;

  async function run() {
    while (!stopped) {
      controller = new AbortController();
      try {
        const r = await fetch('/api/stream', {
          headers: headers({ Accept: 'text/event-stream' }),
          signal: controller.signal,
          cache: 'no-store',
        });
        if (!r.ok) {
          const e = await errorOf('/api/stream', r);
          onState('refused', e);
          // A missing or wrong token does not fix itself: wait for a new one.
          if (r.status === 401 || r.status === 403) return;
          throw e;
        }
        onState('open');
        delay = 1000;
        const parser = new sse_parser((name, data) => {
          if (name !== 'update') return;
          try {
            onUpdate(JSON.parse(data));
          } catch (err) {
            console.error('musel: bad stream event', err, data);
          }
        });
        const reader = r.body.pipeThrough(new TextDecoderStream()).getReader();
        for (;;) {
          const { value, done } = await reader.read();
          if (done) break;
          parser.push(value);
        }
        onState('closed', new Error('the server closed the stream'));
      } catch (err) {
        if (stopped) return;
        onState('closed', err);
      }
      await new Promise((resolve) => setTimeout(resolve, delay));
      delay = Math.min(delay * 2, 10000);
    }
  }

  run();
  return {
    stop() {
      stopped = true;
      if (controller) controller.abort();
    },
  };
}
