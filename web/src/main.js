import 'uplot/dist/uPlot.min.css';
import './app.css';
import uPlot from 'uplot';

const status = document.getElementById('status');
const body = document.querySelector('#fleet tbody');

function cell(text) {
  const td = document.createElement('td');
  td.textContent = text;
  return td;
}

async function refresh() {
  const r = await fetch('/api/fleet');
  if (!r.ok) {
    status.textContent = `GET /api/fleet: HTTP ${r.status}`;
    return;
  }
  const fleet = await r.json();
  body.replaceChildren(...fleet.sessions.map((s) => {
    const tr = document.createElement('tr');
    tr.append(cell(s.robot), cell(s.state), cell(s.supervisor_state), cell(s.decision ?? '—'),
              cell(s.enabled.join(', ')),
              cell(s.last_events.map((e) => `${e.event}@${e.time.toFixed(2)}`).join(' ')),
              cell(String(s.missions)),
              cell(Object.entries(s.outcomes).map(([k, v]) => `${k}: ${v}`).join(', ')));
    return tr;
  }));
  status.textContent = `${fleet.sessions.length} sessions at t = ${fleet.time.toFixed(1)} s (uPlot ${typeof uPlot === 'function' ? 'loaded' : 'missing'})`;
}

refresh();
setInterval(refresh, 1000);
