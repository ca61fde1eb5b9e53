// Boot: the job list first (so the page shows something useful at once), then the form and the charts.
// plotly.js (4.8 MB) is loaded after the list is painted.

import { api, listOf, setToken } from './api.js';
import { curveTraces, drawTraces, initCurves } from './curves.js';
import { initDecomposition, setCursor, timings } from './decomposition.js';
import { initDelayTable } from './delay_table.js';
import { initDiagnostics } from './diagnostics.js';
import { formatInt } from './format.js';
import { initJobs, renderJobs } from './jobs.js';
import { initLaunch } from './launch.js';
import { loadPlotly } from './plots.js';
import { isReadonly, store } from './store.js';
import { loadHistory, syncStream } from './stream.js';
import { viewer } from './viewer.js';

const POLL_MS = 2000;
let firstJobs = true;

async function refreshJobs() {
  try {
    store.setJobs(listOf(await api.jobs(), 'jobs'));
    if (firstJobs) {
      firstJobs = false;
      chooseDefaults();
      performance.mark('vdfp:jobs-listed');
      requestAnimationFrame(() => setTimeout(() => performance.mark('vdfp:jobs-painted'), 0));
    }
  } catch (err) {
    setServerStatus(`server unreachable: ${err.message}`, true);
  }
}

/** On a first visit: plot the demo and running jobs, explore a VD-DDPG one, under a reward delay if there is
 * one (the paper's showcase: HalfCheetah with sparse d=32 among the shipped demos). */
function chooseDefaults() {
  const jobs = store.order.map((id) => store.jobs.get(id));
  const pick = jobs.filter((j) => isReadonly(j) || j.status === 'running').slice(0, 10);
  for (const j of pick) store.selected.add(j.id);
  store.emit('selection', {});
  const vd = pick.filter((j) => j.config?.algo === 'vd-ddpg');
  const delayed = vd.find((j) => j.config?.delay_mode !== 'none' && j.config?.delay > 0);
  const focus = delayed ?? vd[0] ?? pick[0] ?? jobs[0];
  if (focus) store.setFocus(focus.id);
}

function setServerStatus(text, bad = false) {
  const el = document.getElementById('server-status');
  el.textContent = text;
  el.classList.toggle('bad', bad);
}

async function refreshHealth() {
  try {
    const h = await api.health();
    setServerStatus(`${formatInt(h.jobs_running)} running · ${formatInt(h.jobs_queued)} queued · `
      + `up to ${formatInt(h.max_jobs)} at once`);
    if (h.token_required) askToken();
  } catch (err) {
    setServerStatus(`server unreachable: ${err.message}`, true);
  }
}

function askToken() {
  if (document.getElementById('token-form') || sessionStorage.getItem('vdfp-token')) return;
  const form = document.createElement('form');
  form.id = 'token-form';
  form.className = 'token-form';
  form.innerHTML = '<label>Access token <input type="password" id="token-input" autocomplete="off"></label>'
    + '<button type="submit">Use</button>';
  form.addEventListener('submit', (e) => {
    e.preventDefault();
    setToken(document.getElementById('token-input').value);
    form.remove();
  });
  document.querySelector('.topbar').append(form);
}

function onLaunched(jobs) {
  for (const j of jobs) store.selected.add(j.id);
  for (const j of jobs) store.upsertJob(j);
  store.emit('selection', {});
  const focus = jobs.find((j) => j.config?.algo === 'vd-ddpg') ?? jobs[0];
  if (focus) store.setFocus(focus.id);
  document.getElementById('launch-panel').open = false;
  refreshJobs();
}

async function boot() {
  initJobs({ refresh: refreshJobs });
  store.on('jobs', syncStream);
  // A job that just ended drops off the live stream: fetch its last records once.
  store.on('jobs', ({ ended }) => {
    for (const id of ended ?? []) if (store.metrics.has(id)) loadHistory(id);
  });
  store.on('selection', syncStream);
  store.on('focus', syncStream);
  store.on('status-record', () => refreshJobs());
  await refreshJobs();
  renderJobs();
  setInterval(refreshJobs, POLL_MS);
  refreshHealth();
  setInterval(refreshHealth, 10000);
  // The rest needs plotly.js; it starts loading now, after the list is on screen.
  loadPlotly();
  initLaunch({ onLaunched }).then(() => {
    const panel = document.getElementById('launch-panel');
    if (!store.order.some((id) => !isReadonly(store.jobs.get(id)))) panel.open = true;
    document.body.dataset.formReady = '1';
  }).catch((err) => {
    document.getElementById('form-error').textContent = `The form could not be built: ${err.message}`;
  });
  initCurves();
  initDecomposition();
  initDiagnostics();
  initDelayTable();
  viewer.init();
  document.body.dataset.ready = '1';
}

// For the benchmark and for debugging from the console.
window.vdfp = { store, timings, setCursor, curves: { curveTraces, drawTraces } };

boot();
