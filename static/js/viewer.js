// The 3D view: the viewer's page in an iframe, attached to this tab's own view key, sharing the time cursor
// with the decomposition plot (protocol in docs/viewer.md). The panel stays hidden when no viewer runs.

import { api } from './api.js';

const CURSOR_INTERVAL_MS = 50; // the protocol asks for at most ~20 cursor moves a second

function viewKey() {
  let key = sessionStorage.getItem('vdfp-view');
  if (!key) {
    key = `tab-${Math.random().toString(36).slice(2, 10)}`;
    sessionStorage.setItem('vdfp-view', key);
  }
  return key;
}

class Viewer {
  constructor() {
    this.available = false;
    this.key = null;
    this.listeners = [];
    this.events = null;
    this.lastSent = 0;
    this.pendingT = null;
    this.timer = null;
    this.lastT = null;
  }

  async init() {
    const panel = document.getElementById('viewer-panel');
    const frame = document.getElementById('viewer-frame');
    this.key = viewKey();
    let info = null;
    try {
      info = await api.viewer(this.key);
    } catch { /* no viewer route: the panel stays hidden */ }
    const src = info?.view_url ?? info?.url;
    if (!info || info.running === false || info.available === false || !src) {
      panel.hidden = true;
      return;
    }
    this.available = true;
    frame.src = src;
    panel.hidden = false;
    document.getElementById('viewer-note').textContent = 'drag to orbit; hover the decomposition plot to scrub';
    this.events = new EventSource(`/api/viewer/views/${encodeURIComponent(this.key)}/events`);
    this.events.addEventListener('cursor', (e) => {
      let state;
      try { state = JSON.parse(e.data); } catch { return; }
      if (!Number.isFinite(state.t) || state.t === this.lastT) return;
      this.lastT = state.t;
      for (const fn of this.listeners) fn(state.t);
    });
  }

  onCursor(fn) {
    this.listeners.push(fn);
  }

  async loadEpisode({ job, step, seed }) {
    if (!this.available) return;
    try {
      await api.viewerEpisode({ job, step, seed, view: this.key });
    } catch { /* the plot works without the 3D view */ }
  }

  /** Moves the view to frame t (throttled; the last value always goes out). */
  seek(t) {
    if (!this.available) return;
    this.pendingT = Math.max(0, Math.round(t));
    const wait = CURSOR_INTERVAL_MS - (performance.now() - this.lastSent);
    if (this.timer) return;
    this.timer = setTimeout(() => this.flush(), Math.max(0, wait));
  }

  flush() {
    this.timer = null;
    if (this.pendingT === null) return;
    const t = this.pendingT;
    this.pendingT = null;
    this.lastSent = performance.now();
    this.lastT = t;
    fetch(`/api/viewer/views/${encodeURIComponent(this.key)}/cursor`, {
      method: 'PUT', headers: { 'Content-Type': 'application/json', ...api.authHeaders() },
      body: JSON.stringify({ t, playing: false }),
    }).catch(() => {});
  }
}

export const viewer = new Viewer();
