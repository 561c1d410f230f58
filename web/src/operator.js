// The token form and the operator panel. The buttons are always there: whether a request is
// allowed is the server's decision (HTTP 401 without a valid token, 403 without the operator
// role), and the panel says what the server answered.
import { api, apiBlob, api_error, token, setToken } from './api.js';
import { el, setText } from './dom.js';

export class operator_panel {
  constructor(onToken) {
    this.result = document.getElementById('operator-result');
    this.tokenState = document.getElementById('token-state');
    this.select = document.getElementById('supervisor-select');
    this.onToken = onToken;
    const form = document.getElementById('token-form');
    const input = document.getElementById('token-input');
    form.addEventListener('submit', (e) => {
      e.preventDefault();
      setToken(input.value.trim());
      input.value = '';
      this.showToken();
      this.onToken();
    });
    document.getElementById('token-forget').addEventListener('click', () => {
      setToken('');
      this.showToken();
      this.onToken();
    });
    const on = (id, f) => document.getElementById(id).addEventListener('click', () => this.run(id, f));
    on('supervisors-list', () => this.list());
    on('supervisor-load', () => this.load());
    on('adaptation-pause', () => this.pause(true));
    on('adaptation-resume', () => this.pause(false));
    on('download-costs', () => this.download('/api/operator/costs.csv', 'costs.csv'));
    on('download-policy', () => this.download('/api/operator/policy.json', 'policy.json'));
    this.showToken();
  }

  showToken() {
    setText(this.tokenState, token() ? 'A token is set for this tab (kept in sessionStorage until the tab closes).'
      : 'No token: viewing only where the DCM allows it; operator requests are refused by the DCM.');
  }

  /// Shows the outcome of one operator request; a refusal names the status and the reason.
  async run(action, f) {
    this.result.className = 'result busy';
    setText(this.result, 'Asking the DCM…');
    try {
      const message = await f();
      this.result.className = 'result ok';
      this.result.dataset.status = '200';
      setText(this.result, message);
    } catch (err) {
      this.result.className = 'result error';
      if (err instanceof api_error) {
        this.result.dataset.status = String(err.status);
        const why = err.status === 401 ? 'no valid token'
          : err.status === 403 ? (token() ? 'this token lacks the operator role' : 'operator requests need an operator token') : '';
        setText(this.result, `Refused by the DCM: HTTP ${err.status}${why ? ` (${why})` : ''}: ${err.serverMessage || ''}`.trim());
      } else {
        this.result.dataset.status = 'network';
        setText(this.result, `The request failed: ${err.message}`);
      }
    }
    this.result.dataset.action = action;
  }

  async list() {
    const j = await api('/api/operator/supervisors');
    const names = Array.isArray(j) ? j : j.supervisors || [];
    this.select.replaceChildren(...names.map((n) => el('option', { value: typeof n === 'string' ? n : n.name, text: typeof n === 'string' ? n : n.name })));
    if (!names.length) this.select.replaceChildren(el('option', { value: '', text: '(the supervisors folder is empty)' }));
    return `${names.length} supervisor file${names.length === 1 ? '' : 's'} in the DCM's --supervisors folder.`;
  }

  async load() {
    const name = this.select.value;
    if (!name) throw new Error('choose a supervisor first (List shows the files of --supervisors)');
    const j = await api('/api/operator/load', { name });
    return `Loaded ${j.supervisor ?? name}${j.generation ? ` as generation ${j.generation}` : ''}; it applies at each session's next reset.`;
  }

  async pause(paused) {
    const j = await api('/api/operator/adaptation', { paused });
    return `Adaptation ${(j.paused ?? paused) ? 'paused' : 'resumed'}.`;
  }

  async download(path, name) {
    const blob = await apiBlob(path);
    const url = URL.createObjectURL(blob);
    const a = el('a', { href: url, download: name });
    document.body.append(a);
    a.click();
    a.remove();
    setTimeout(() => URL.revokeObjectURL(url), 10000);
    return `Downloaded ${name} (${blob.size} bytes).`;
  }
}
