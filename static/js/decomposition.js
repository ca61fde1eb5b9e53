// The decomposition view: along one episode of a checkpoint's policy, U(P(s_t, a_t)) over K latent draws
// (mean and 10-90% band) beside the Monte Carlo returns G^L_t and G_t (and Q(s_t, a_t) for DDPG), a
// predicted-vs-MC scatter, and RMSE / bias / correlation. The server caches the episode, so moving c only
// re-evaluates the predictions; requests are coalesced so that the newest slider value always wins.

import { api, ApiError, listOf } from './api.js';
import { formatDuration, formatInt, formatNumber, formatSteps } from './format.js';
import { algoColor, baseLayout, emptyLayout, loadPlotly, PLOT_CONFIG, withAlpha } from './plots.js';
import { jobTitle } from './runs.js';
import { isReadonly, store } from './store.js';
import { viewer } from './viewer.js';

// No wait before the first request of a drag: requests are coalesced instead (one in flight, the newest queued).
const DEBOUNCE_MS = 0;
const TARGET_LABEL = { mc_truncated: 'G^L_t (truncated MC)', mc_full: 'G_t (full MC)' };

const ui = {};
const state = {
  job: null, steps: [], followLatest: true, result: null, inFlight: false, queued: null, timer: null,
  inputAt: null, sending: null, episodeKey: null, cursor: null, cursorFrame: null, rendering: false, downloads: new Map(),
};
export const timings = []; // {what, ms}: input -> plot painted, for the benchmark

function params() {
  return {
    step: ui.step.value === '' ? null : Number(ui.step.value),
    clip: ui.noclip.checked ? null : Number(ui.clip.value),
    samples: Math.max(1, Math.round(Number(ui.samples.value) || 32)),
    seed: Math.max(0, Math.round(Number(ui.seed.value) || 0)),
  };
}

function setStatus(text) {
  ui.status.textContent = text;
}

async function loadCheckpoints() {
  const id = state.job;
  if (!id) return;
  let steps = [];
  try {
    const list = listOf(await api.checkpoints(id), 'checkpoints');
    state.downloads = new Map(list.filter((c) => c.download).map((c) => [String(c.step), c.download]));
    steps = list.map((c) => (typeof c === 'number' ? c : c.step)).filter(Number.isFinite).sort((a, b) => a - b);
  } catch { /* no checkpoints yet */ }
  if (id !== state.job) return;
  const prev = ui.step.value;
  state.steps = steps;
  ui.step.replaceChildren(...[...steps].reverse().map((s, i) => {
    const o = document.createElement('option');
    o.value = String(s);
    o.textContent = `${formatSteps(s)} steps${i === 0 ? ' (latest)' : ''}`;
    return o;
  }));
  ui.step.disabled = !steps.length;
  if (!steps.length) {
    ui.download.hidden = true;
    showEmpty('No checkpoint yet: the view fills in at the job\'s first checkpoint.');
    return;
  }
  const latest = String(steps[steps.length - 1]);
  ui.step.value = state.followLatest || !steps.includes(Number(prev)) ? latest : prev;
  syncDownload();
  if (ui.step.value !== prev || !state.result) request();
}

async function showNote(note) {
  const Plotly = await loadPlotly();
  await Plotly.react(ui.plot, [], emptyLayout(note), PLOT_CONFIG);
}

async function showEmpty(note) {
  const Plotly = await loadPlotly();
  state.result = null;
  await Plotly.react(ui.plot, [], emptyLayout(note), PLOT_CONFIG);
  await Plotly.react(ui.scatter, [], emptyLayout(''), PLOT_CONFIG);
  ui.summary.replaceChildren();
  setStatus('');
}

/** Schedules a probe with the current controls; a burst of slider events sends one request. */
export function request({ debounce = 0 } = {}) {
  clearTimeout(state.timer);
  state.timer = setTimeout(() => send(params()), debounce);
}

function sameParams(a, b) {
  return Boolean(a && b) && a.step === b.step && a.clip === b.clip && a.samples === b.samples && a.seed === b.seed;
}

async function send(p) {
  if (!state.job || p.step === null) return;
  if (state.inFlight) {
    state.queued = sameParams(p, state.sending) ? null : p;
    return;
  }
  state.inFlight = true;
  state.sending = p;
  const id = state.job;
  const t0 = performance.now();
  const inputAt = state.inputAt; // the newest slider move that this request answers
  state.inputAt = null;
  setStatus('computing…');
  if (!state.result) showNote('Running one episode of this checkpoint\'s policy…');
  try {
    const result = await api.valueProbe(id, p);
    if (id !== state.job) return;
    const t1 = performance.now();
    await render(result, p);
    const t2 = performance.now();
    await nextFrame(); // counted once painted
    const now = performance.now();
    const start = inputAt ?? t0;
    const ms = now - start;
    await drawScatter(result, `${id}|${result.step}|${p.seed}`);
    await nextFrame();
    timings.push({ what: 'probe', clip: p.clip, ms, request: t1 - t0, render: t2 - t1, paint: now - t2,
      withScatter: performance.now() - start });
    ui.plot.dataset.redrawMs = ms.toFixed(0);
    const key = `${id}|${result.step}|${p.seed}`;
    setStatus(key === state.episodeKey ? `Redrawn in ${formatDuration(ms / 1000, true)}.`
      : `Episode run and drawn in ${formatDuration(ms / 1000, true)}; it is cached now${
        result.predicted ? ', so moving c only redraws the predictions' : ''}.`);
    if (key !== state.episodeKey) {
      state.episodeKey = key;
      viewer.loadEpisode({ job: id, step: result.step, seed: p.seed, length: result.length });
    }
  } catch (err) {
    if (id === state.job) {
      if (err instanceof ApiError && err.status === 404) showEmpty('No checkpoint to probe yet.');
      else setStatus(`Value probe failed: ${err.message}`);
    }
  } finally {
    state.inFlight = false;
    state.sending = null;
    if (state.queued) {
      const q = state.queued;
      state.queued = null;
      send(q);
    }
  }
}

function nextFrame() {
  return new Promise((resolve) => requestAnimationFrame(() => resolve()));
}

function bandTraces(t, pred, color) {
  return [
    { x: t.concat([...t].reverse()), y: pred.p90.concat([...pred.p10].reverse()), type: 'scatter',
      mode: 'lines', fill: 'toself', fillcolor: withAlpha(color, 0.22), line: { width: 0 },
      name: 'U(P(s,a)) 10–90%', hoverinfo: 'skip' },
    { x: t, y: pred.mean, type: 'scatter', mode: 'lines', line: { color, width: 2 },
      name: 'U(P(s,a)) mean', hovertemplate: 't=%{x}: %{y:.3g}<extra>U(P(s,a))</extra>' },
  ];
}

async function render(r, p) {
  const Plotly = await loadPlotly();
  state.rendering = true;
  try {
    await draw(Plotly, r, p);
  } finally {
    state.rendering = false;
  }
}

async function draw(Plotly, r, p) {
  state.result = r;
  const t = r.t ?? r.mc_full.map((_, i) => i);
  const isVd = Boolean(r.predicted);
  const color = algoColor(r.algo ?? (isVd ? 'vd-ddpg' : 'ddpg'));
  const traces = [];
  let predicted;
  if (isVd) {
    traces.push(...bandTraces(t, r.predicted, color));
    predicted = r.predicted.mean;
  } else {
    predicted = r.q ?? [];
    traces.push({ x: t, y: predicted, type: 'scatter', mode: 'lines', line: { color, width: 2 },
      name: 'Q(s,a) (critic)', hovertemplate: 't=%{x}: %{y:.3g}<extra>Q(s,a)</extra>' });
  }
  if (r.mc_truncated) {
    traces.push({ x: t, y: r.mc_truncated, type: 'scatter', mode: 'lines',
      line: { color: '#495057', width: 1.5, dash: 'dash' }, name: TARGET_LABEL.mc_truncated,
      hovertemplate: 't=%{x}: %{y:.3g}<extra>G^L_t</extra>' });
  }
  traces.push({ x: t, y: r.mc_full, type: 'scatter', mode: 'lines', line: { color: '#111', width: 1.5 },
    name: TARGET_LABEL.mc_full, hovertemplate: 't=%{x}: %{y:.3g}<extra>G_t</extra>' });

  const uirev = `${state.job}|${r.step}|${p.seed}`;
  if (state.cursor !== null && !(state.cursor >= 0 && state.cursor <= t.length)) state.cursor = null;
  const shapes = state.cursor !== null ? [cursorShape(state.cursor)] : [];
  await Plotly.react(ui.plot, traces, baseLayout({
    uirevision: uirev,
    margin: { l: 56, r: 12, t: 28, b: 40 },
    xaxis: { title: { text: 'time step t of the episode' }, gridcolor: '#e9ecef', automargin: true },
    yaxis: { title: { text: 'return' }, gridcolor: '#e9ecef', automargin: true },
    shapes,
  }), PLOT_CONFIG);
  ui.plot.dataset.revision = String(Number(ui.plot.dataset.revision ?? 0) + 1);
  if (!ui.plot.dataset.hoverBound) {
    ui.plot.dataset.hoverBound = '1';
    ui.plot.on('plotly_hover', (ev) => {
      const pt = ev.points?.[0];
      if (pt && Number.isFinite(pt.x)) setCursor(pt.x);
    });
  }

  const targetKey = r.summary?.target ?? (isVd ? 'mc_truncated' : 'mc_full');
  const s = r.summary ?? {};
  const items = [
    ['RMSE', formatNumber(s.rmse)], ['bias', formatNumber(s.bias)], ['correlation', formatNumber(s.corr, 2)],
    ['against', TARGET_LABEL[targetKey] ?? targetKey],
    ['episode return', formatNumber(r.return)], ['length', formatInt(r.length)],
    ...(isVd ? [['c', r.clip === null || r.clip === undefined ? 'no clip' : formatNumber(r.clip)],
      ['K', formatInt(r.samples)]] : []),
    ['checkpoint', `${formatSteps(r.step)} steps`],
  ];
  ui.summary.replaceChildren(...items.map(([k, v]) => {
    const pair = document.createElement('div');
    const dt = document.createElement('dt');
    dt.textContent = k;
    const dd = document.createElement('dd');
    dd.textContent = v;
    dd.dataset.key = k;
    pair.append(dt, dd);
    return pair;
  }));
}

/** The predicted-vs-MC scatter; drawn a frame after the time plot, which is what the c slider is watched on. */
async function drawScatter(r, uirev) {
  const Plotly = await loadPlotly();
  const isVd = Boolean(r.predicted);
  const color = algoColor(r.algo ?? (isVd ? 'vd-ddpg' : 'ddpg'));
  const predicted = isVd ? r.predicted.mean : (r.q ?? []);
  const targetKey = r.summary?.target ?? (isVd ? 'mc_truncated' : 'mc_full');
  const target = r[targetKey] ?? r.mc_full;
  let lo = Infinity;
  let hi = -Infinity;
  for (const v of target.concat(predicted)) {
    if (v < lo) lo = v;
    if (v > hi) hi = v;
  }
  await Plotly.react(ui.scatter, [
    { x: target, y: predicted, type: 'scattergl', mode: 'markers', name: 'steps',
      marker: { color: withAlpha(color, 0.5), size: 5 },
      hovertemplate: `${TARGET_LABEL[targetKey] ?? targetKey}: %{x:.3g}<br>predicted: %{y:.3g}<extra></extra>` },
  ], baseLayout({
    uirevision: uirev,
    showlegend: false,
    margin: { l: 56, r: 12, t: 28, b: 40 },
    xaxis: { title: { text: `${TARGET_LABEL[targetKey] ?? targetKey}` }, gridcolor: '#e9ecef', automargin: true },
    yaxis: { title: { text: isVd ? 'U(P(s,a)) mean' : 'Q(s,a)' }, gridcolor: '#e9ecef', automargin: true },
    shapes: Number.isFinite(lo) ? [{ type: 'line', x0: lo, y0: lo, x1: hi, y1: hi,
      line: { color: '#adb5bd', dash: 'dot', width: 1 } }] : [],
    annotations: [{ text: 'diagonal: prediction = MC return', xref: 'paper', yref: 'paper', x: 0, y: 1.06,
      showarrow: false, font: { size: 11, color: '#868e96' }, xanchor: 'left' }],
  }), PLOT_CONFIG);
}

function syncDownload() {
  const href = state.downloads.get(ui.step.value);
  ui.download.hidden = !href;
  if (href) {
    ui.download.href = href;
    ui.download.textContent = `Download checkpoint (${formatSteps(Number(ui.step.value))} steps)`;
  }
}

function cursorShape(t) {
  return { type: 'line', xref: 'x', yref: 'paper', x0: t, x1: t, y0: 0, y1: 1,
    line: { color: '#f08c00', width: 1.5 } };
}

/** Moves the shared time cursor (from a hover here, or from the 3D view). */
export function setCursor(t, { fromViewer = false } = {}) {
  if (!state.result || t === state.cursor) return;
  // A cursor outside the episode (a late event about an earlier, longer one) would stretch the x-axis.
  if (t !== null && !(t >= 0 && t <= (state.result.length ?? Infinity))) return;
  state.cursor = t;
  if (!fromViewer && t !== null) viewer.seek(t);
  if (state.cursorFrame) return; // one relayout per frame, however fast the 3D view plays
  state.cursorFrame = requestAnimationFrame(() => {
    state.cursorFrame = null;
    if (state.rendering || !state.result) return;
    window.Plotly.relayout(ui.plot, { shapes: state.cursor === null ? [] : [cursorShape(state.cursor)] });
  });
}

function onFocus() {
  const id = store.focus;
  state.job = id;
  state.result = null;
  state.followLatest = true;
  state.episodeKey = null;
  state.cursor = null;
  const job = id ? store.jobs.get(id) : null;
  ui.title.textContent = job ? `— ${jobTitle(job)} · seed ${job.config?.seed ?? 0}` : '';
  updateApplyButton();
  if (!id) { showEmpty('Click a job\'s name in the list to explore it.'); return; }
  const clip = job.config?.clip;
  if (clip === null) ui.noclip.checked = true;
  else if (Number.isFinite(clip)) { ui.noclip.checked = false; ui.clip.value = String(clip); }
  syncClipLabel();
  loadCheckpoints();
}

function updateApplyButton() {
  const job = state.job ? store.jobs.get(state.job) : null;
  // DDPG has no latent draws: c and K mean nothing for its critic.
  const latent = !job || job.config?.algo !== 'ddpg';
  ui.samples.disabled = !latent;
  ui.noclip.disabled = !latent;
  ui.clip.disabled = !latent || ui.noclip.checked;
  ui.clip.title = latent ? '' : 'DDPG\'s critic has no latent draws';
  const ok = job && job.status === 'running' && job.config?.algo === 'vd-ddpg' && !isReadonly(job);
  ui.applyClip.disabled = !ok;
  ui.applyClip.title = ok ? 'Use this c for the job\'s training from its next update'
    : 'Only a running VD-DDPG job can take a new c';
}

function syncClipLabel() {
  ui.clip.disabled = ui.noclip.checked || ui.noclip.disabled;
  ui.clipOut.textContent = ui.noclip.checked ? 'no clip' : Number(ui.clip.value).toFixed(2);
}

export function initDecomposition() {
  Object.assign(ui, {
    plot: document.getElementById('decomp-plot'), scatter: document.getElementById('scatter-plot'),
    step: document.getElementById('probe-step'), seed: document.getElementById('probe-seed'),
    samples: document.getElementById('probe-samples'), clip: document.getElementById('probe-clip'),
    clipOut: document.getElementById('probe-clip-value'), noclip: document.getElementById('probe-noclip'),
    applyClip: document.getElementById('probe-apply-clip'), summary: document.getElementById('probe-summary'),
    status: document.getElementById('probe-status'), title: document.getElementById('decomp-job'),
    download: document.getElementById('probe-download'),
  });
  ui.clip.addEventListener('input', () => {
    state.inputAt = performance.now();
    syncClipLabel();
    request({ debounce: DEBOUNCE_MS });
  });
  ui.noclip.addEventListener('change', () => { syncClipLabel(); request(); });
  ui.step.addEventListener('change', () => {
    syncDownload();
    state.followLatest = ui.step.value === String(state.steps[state.steps.length - 1]);
    request();
  });
  ui.seed.addEventListener('change', () => request());
  ui.samples.addEventListener('change', () => request());
  ui.applyClip.addEventListener('click', async () => {
    try {
      await api.patchJob(state.job, { clip: ui.noclip.checked ? null : Number(ui.clip.value) });
      setStatus(`c = ${ui.clipOut.textContent} sent to the job; it applies from the next update.`);
    } catch (err) {
      setStatus(`Could not change c: ${err.message}`);
    }
  });
  viewer.onCursor((t) => setCursor(t, { fromViewer: true }));
  store.on('focus', onFocus);
  store.on('jobs', updateApplyButton);
  store.on('metrics', ({ id, records }) => {
    if (id === state.job && records.some((r) => r.kind === 'checkpoint')) loadCheckpoints();
  });
  onFocus();
}
