// Simulated robots for the browser tests: each one a TCP session with the DCM speaking the
// JSON-lines protocol (docs/protocol.md), walking the plant as tests/test_adapt.cpp's walker
// does: the DCM's decision where it gives one, else a random uncontrollable event possible at
// the state, at most 40 events a mission. Seeded, so a run is reproducible.
import net from 'node:net';

/// mulberry32: a small seeded generator, enough to pick events.
export function rng(seed) {
  let a = seed >>> 0;
  return () => {
    a = (a + 0x6d2b79f5) >>> 0;
    let t = a;
    t = Math.imul(t ^ (t >>> 15), t | 1);
    t ^= t + Math.imul(t ^ (t >>> 7), t | 61);
    return ((t ^ (t >>> 14)) >>> 0) / 4294967296;
  };
}

export class robot {
  /// plant: the reply of GET /api/plant (names of states, events and transitions).
  constructor(plant, seed) {
    this.random = rng(seed);
    this.seed = seed;
    this.uncontrollable = new Map(); // state name -> [event names]
    const controllable = new Set(plant.events.filter((e) => e.controllable).map((e) => e.name));
    for (const [from, event] of plant.transitions) {
      if (controllable.has(event)) continue;
      if (!this.uncontrollable.has(from)) this.uncontrollable.set(from, []);
      this.uncontrollable.get(from).push(event);
    }
    this.missions = 0;
    this.last = null;
    this.lines = [];
    this.waiting = [];
    this.buffer = '';
  }

  connect(port, token) {
    return new Promise((resolve, reject) => {
      this.socket = net.connect({ host: '127.0.0.1', port }, () => {});
      this.socket.setNoDelay(true);
      this.socket.setEncoding('utf8');
      this.socket.on('data', (chunk) => {
        this.buffer += chunk;
        let nl;
        while ((nl = this.buffer.indexOf('\n')) >= 0) {
          const line = this.buffer.slice(0, nl);
          this.buffer = this.buffer.slice(nl + 1);
          const w = this.waiting.shift();
          if (w) w.resolve(JSON.parse(line));
          else this.lines.push(line);
        }
      });
      this.socket.on('error', (e) => {
        for (const w of this.waiting.splice(0)) w.reject(e);
        reject(e);
      });
      this.next().then(async (hello) => {
        if (hello.auth === 'required') hello = await this.request({ type: 'hello', token });
        if (!hello.ok && hello.type === 'error') reject(new Error(`the DCM refused the robot: ${hello.message}`));
        this.greeting = hello;
        this.session = hello.session;
        resolve(hello);
      }, reject);
    });
  }

  next() {
    if (this.lines.length) return Promise.resolve(JSON.parse(this.lines.shift()));
    return new Promise((resolve, reject) => {
      const timer = setTimeout(() => reject(new Error('the DCM did not answer within 10 s')), 10000);
      this.waiting.push({
        resolve: (v) => { clearTimeout(timer); resolve(v); },
        reject: (e) => { clearTimeout(timer); reject(e); },
      });
    });
  }

  request(obj) {
    this.socket.write(`${JSON.stringify(obj)}\n`);
    return this.next();
  }

  /// event: the event's name; pose: {x, y, angle} sent with it (the arena's), when given.
  async report(event, pose) {
    const r = await this.request(pose ? { type: 'event', event, pose } : { type: 'event', event });
    if (!r.ok) throw new Error(`the DCM refused '${event}' at '${this.last.state_name}': ${r.message}`);
    this.last = r;
    return r;
  }

  /// The next report of the walk, or null when the robot has nothing to report here.
  step(pose) {
    const at = this.last;
    if (at.decision) return this.report(at.decision, pose);
    const choices = this.uncontrollable.get(at.state_name) || [];
    if (!choices.length) return null;
    return this.report(choices[Math.floor(this.random() * choices.length)], pose);
  }

  async reset() {
    this.last = await this.request({ type: 'reset', seed: this.seed * 100000 + this.missions });
    if (!this.last.ok) throw new Error(`reset refused: ${this.last.message}`);
    return this.last;
  }

  /// One whole mission: a reset, then up to 40 events.
  async mission() {
    await this.reset();
    for (let e = 0; e < 40; ++e) {
      const p = this.step();
      if (!p) break;
      await p;
    }
    this.missions++;
  }

  /// Starts a mission and walks until the DCM has a decision for the robot (or 40 events), and
  /// stays there: the fleet table then shows a decision. Returns the DCM's last reply.
  async stopAtDecision() {
    await this.reset();
    for (let e = 0; e < 40 && !this.last.decision; ++e) {
      const p = this.step();
      if (!p) break;
      await p;
    }
    return this.last;
  }

  stats() {
    return this.request({ type: 'stats' });
  }

  close() {
    if (this.socket) this.socket.destroy();
  }
}
