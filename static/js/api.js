// The dashboard's only door to the server: JSON over HTTP on the page's own origin.

export class ApiError extends Error {
  constructor(status, detail) {
    super(messageOf(status, detail));
    this.status = status;
    this.detail = detail;
  }

  /** {field: message} from a FastAPI 422 (`detail[].loc` names the field as its last string part). */
  fieldErrors(knownFields) {
    const out = {};
    if (!Array.isArray(this.detail)) return out;
    for (const item of this.detail) {
      const loc = Array.isArray(item.loc) ? item.loc : [];
      const field = [...loc].reverse().find((p) => typeof p === 'string' && knownFields.has(p));
      if (field && !out[field]) out[field] = item.msg || String(item);
    }
    return out;
  }
}

function messageOf(status, detail) {
  if (typeof detail === 'string') return detail;
  if (Array.isArray(detail)) {
    return detail.map((d) => `${(d.loc || []).filter((p) => p !== 'body').join('.')}: ${d.msg}`).join('; ');
  }
  if (detail && typeof detail === 'object') return detail.message || JSON.stringify(detail);
  return `HTTP ${status}`;
}

let token = sessionStorage.getItem('vdfp-token') || '';

export function setToken(value) {
  token = value || '';
  if (token) sessionStorage.setItem('vdfp-token', token); else sessionStorage.removeItem('vdfp-token');
}

function authHeaders() {
  return token ? { Authorization: `Bearer ${token}` } : {};
}

async function request(method, path, body, { signal } = {}) {
  const init = { method, headers: { Accept: 'application/json', ...authHeaders() }, signal };
  if (body !== undefined) {
    init.headers['Content-Type'] = 'application/json';
    init.body = JSON.stringify(body);
  }
  const res = await fetch(path, init);
  const text = await res.text();
  let data = null;
  if (text) {
    try { data = JSON.parse(text); } catch { data = text; }
  }
  if (!res.ok) throw new ApiError(res.status, data && typeof data === 'object' && 'detail' in data ? data.detail : data);
  return data;
}

const enc = encodeURIComponent;

export const api = {
  authHeaders,
  health: () => request('GET', '/api/health'),
  envs: () => request('GET', '/api/envs'),
  algorithms: () => request('GET', '/api/algorithms'),
  jobs: () => request('GET', '/api/jobs'),
  job: (id) => request('GET', `/api/jobs/${enc(id)}`),
  createJob: (config) => request('POST', '/api/jobs', config),
  createComparison: (body) => request('POST', '/api/comparisons', body),
  patchJob: (id, changes) => request('PATCH', `/api/jobs/${enc(id)}`, changes),
  deleteJob: (id) => request('DELETE', `/api/jobs/${enc(id)}`),
  stopJob: (id) => request('POST', `/api/jobs/${enc(id)}/stop`),
  resumeJob: (id) => request('POST', `/api/jobs/${enc(id)}/resume`),
  metrics: (id, after = 0) => request('GET', `/api/jobs/${enc(id)}/metrics?after=${after}`),
  checkpoints: (id) => request('GET', `/api/jobs/${enc(id)}/checkpoints`),
  valueProbe: (id, body, opts) => request('POST', `/api/jobs/${enc(id)}/value-probe`, body, opts),
  viewer: (view) => request('GET', `/api/viewer${view ? `?view=${enc(view)}` : ''}`),
  viewerEpisode: (body) => request('POST', '/api/viewer/episode', body),
};

/** A list from either a bare JSON array or an object wrapping one under `key` (or a few usual names). */
export function listOf(data, key) {
  if (Array.isArray(data)) return data;
  if (data && typeof data === 'object') {
    for (const k of [key, 'items', 'records', 'jobs', 'envs', 'checkpoints'].filter(Boolean)) {
      if (Array.isArray(data[k])) return data[k];
    }
  }
  return [];
}
