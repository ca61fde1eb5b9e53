// Diagnostics of the explored job: VAE reconstruction and KL, return-model MSE, actor objective (VD-DDPG) or
// critic loss and actor objective (DDPG) against env steps, with a dotted line wherever beta or c was changed
// live (the worker's `control` records). Also the live beta control of a running job.

import { api } from './api.js';
import { formatBeta } from './format.js';
import { algoColor, baseLayout, emptyLayout, loadPlotly, PLOT_CONFIG } from './plots.js';
import { isReadonly, store } from './store.js';

const PANELS = {
  'vd-ddpg': [
    ['vae_recon', 'VAE reconstruction', 'log'], ['vae_kl', 'VAE KL', 'log'],
    ['return_loss', 'return-model MSE', 'log'], ['actor_objective', 'actor objective', 'linear'],
  ],
  ddpg: [['critic_loss', 'critic loss', 'log'], ['actor_objective', 'actor objective', 'linear']],
};
const MIN_INTERVAL_MS = 500;

let gd = null;
let scheduled = false;
let lastDraw = 0;
const ui = {};

function axisName(prefix, i) {
  return i === 0 ? prefix : `${prefix}${i + 1}`;
}

function controlText(rec) {
  const parts = [];
  if ('beta' in rec) parts.push(`β=${formatBeta(rec.beta)}`);
  if ('clip' in rec) parts.push(rec.clip === null ? 'no clip' : `c=${rec.clip}`);
  return parts.join(' ');
}

export function diagnosticsFigure(job, metrics) {
  const algo = job.config?.algo;
  const panels = PANELS[algo] ?? PANELS['vd-ddpg'];
  const color = algoColor(algo);
  const traces = [];
  const annotations = [];
  const shapes = [];
  const layout = baseLayout({
    uirevision: job.id,
    showlegend: false,
    grid: { rows: 1, columns: panels.length, pattern: 'independent', xgap: 0.12 },
    margin: { l: 48, r: 8, t: 34, b: 36 },
  });
  const train = metrics?.train ?? [];
  panels.forEach(([key, title, type], i) => {
    const xs = [];
    const ys = [];
    for (const r of train) {
      const v = r[key];
      if (v === undefined || v === null || !Number.isFinite(v)) continue;
      xs.push(r.step);
      ys.push(v);
    }
    // A log axis only where the loss spans more than a decade (and stays positive).
    const lo = Math.min(...ys);
    const hi = Math.max(...ys);
    const axisType = type === 'log' && lo > 0 && hi / lo > 10 ? 'log' : 'linear';
    const xa = axisName('x', i);
    const ya = axisName('y', i);
    traces.push({ x: xs, y: ys, type: 'scatter', mode: xs.length < 3 ? 'lines+markers' : 'lines', xaxis: xa,
      yaxis: ya, line: { color, width: 1.5 }, name: title,
      hovertemplate: `${title}: %{y:.3g} at %{x:,} steps<extra></extra>` });
    layout[axisName('xaxis', i)] = { gridcolor: '#e9ecef', automargin: true, tickformat: '~s', rangemode: 'tozero',
      title: i === 0 ? { text: 'env steps', standoff: 4 } : undefined };
    layout[axisName('yaxis', i)] = axisType === 'log'
      ? { gridcolor: '#e9ecef', automargin: true, type: 'log', dtick: 1, exponentformat: 'power' }
      : { gridcolor: '#e9ecef', automargin: true, type: 'linear', nticks: 5, tickformat: '.3~g' };
    annotations.push({ text: `<b>${title}</b>${xs.length ? '' : ' (not yet)'}`, showarrow: false,
      xref: `${xa} domain`, yref: `${ya} domain`, x: 0, y: 1.1, xanchor: 'left', yanchor: 'bottom',
      font: { size: 12 } });
    for (const c of metrics?.control ?? []) {
      shapes.push({ type: 'line', xref: xa, yref: `${ya} domain`, x0: c.step, x1: c.step, y0: 0, y1: 1,
        line: { color: '#f08c00', width: 1.5, dash: 'dot' } });
      if (i === 0 || panels.length <= 2) {
        annotations.push({ text: controlText(c), showarrow: false, xref: xa, yref: `${ya} domain`, x: c.step,
          y: 0.98, xanchor: 'left', yanchor: 'top', font: { size: 10, color: '#d9480f' },
          bgcolor: 'rgba(255,255,255,0.8)' });
      }
    }
  });
  layout.annotations = annotations;
  layout.shapes = shapes;
  return { traces, layout };
}

async function draw() {
  scheduled = false;
  lastDraw = performance.now();
  const Plotly = await loadPlotly();
  const job = store.focus ? store.jobs.get(store.focus) : null;
  if (!job) {
    await Plotly.react(gd, [], emptyLayout('Click a job\'s name to see its losses'), PLOT_CONFIG);
    return;
  }
  const { traces, layout } = diagnosticsFigure(job, store.metrics.get(job.id));
  await Plotly.react(gd, traces, layout, PLOT_CONFIG);
  gd.dataset.controls = String(store.metrics.get(job.id)?.control.length ?? 0);
}

function scheduleDraw() {
  if (scheduled) return;
  scheduled = true;
  setTimeout(() => requestAnimationFrame(draw), Math.max(0, MIN_INTERVAL_MS - (performance.now() - lastDraw)));
}

function currentBeta(job) {
  const controls = store.metrics.get(job.id)?.control ?? [];
  for (let i = controls.length - 1; i >= 0; i--) if ('beta' in controls[i]) return controls[i].beta;
  return job.control?.beta ?? job.config?.beta ?? 1000;
}

function syncBetaControl({ resetValue = false } = {}) {
  const job = store.focus ? store.jobs.get(store.focus) : null;
  const ok = job && job.status === 'running' && job.config?.algo === 'vd-ddpg' && !isReadonly(job);
  ui.beta.disabled = !ok;
  ui.apply.disabled = !ok;
  ui.apply.title = ok ? 'Send this β to the running job' : 'Only a running VD-DDPG job (not a demo) can take a new β';
  if (job && resetValue) {
    ui.beta.value = String(Math.log10(currentBeta(job)));
    syncBetaLabel();
  }
}

function betaValue() {
  return Number((10 ** Number(ui.beta.value)).toPrecision(2));
}

function syncBetaLabel() {
  ui.betaOut.textContent = formatBeta(betaValue());
  ui.beta.setAttribute('aria-valuetext', formatBeta(betaValue()));
}

export function initDiagnostics() {
  gd = document.getElementById('diag-plot');
  Object.assign(ui, { beta: document.getElementById('live-beta'), betaOut: document.getElementById('live-beta-value'),
    apply: document.getElementById('live-beta-apply'), status: document.getElementById('live-status') });
  ui.beta.addEventListener('input', syncBetaLabel);
  ui.apply.addEventListener('click', async () => {
    const beta = betaValue();
    ui.status.textContent = '';
    try {
      await api.patchJob(store.focus, { beta });
      ui.status.textContent = `β = ${formatBeta(beta)} sent; marked on the plots once applied.`;
    } catch (err) {
      ui.status.textContent = `Could not change β: ${err.message}`;
    }
  });
  store.on('focus', () => { syncBetaControl({ resetValue: true }); ui.status.textContent = ''; scheduleDraw(); });
  store.on('jobs', () => syncBetaControl());
  store.on('metrics', ({ id, records }) => {
    if (id === store.focus && records.some((r) => r.kind === 'train' || r.kind === 'control')) scheduleDraw();
  });
  syncBetaControl({ resetValue: true });
  scheduleDraw();
}
