// Learning curves: episode return (original reward) against env steps for the plotted jobs. Seeds of one
// setting become a mean line and a min-max band. Live records re-draw through Plotly.react with a fixed
// uirevision, so a zoom or pan survives every update; redraws are batched to at most a few per second.

import { aggregate, smooth } from './series.js';
import { algoColor, baseLayout, DASHES, emptyLayout, loadPlotly, PLOT_CONFIG, withAlpha } from './plots.js';
import { settingKey, settingLabels } from './runs.js';
import { store } from './store.js';

const MIN_INTERVAL_MS = 400;
let gd = null;
let weight = 0.6;
let scheduled = false;
let lastDraw = 0;

/** The plotted jobs as settings: [{key, config, count, runs: [{x, y}]}]. */
function currentSettings() {
  const byKey = new Map();
  for (const id of store.selected) {
    const job = store.jobs.get(id);
    if (!job) continue;
    const key = settingKey(job.config);
    if (!byKey.has(key)) byKey.set(key, { key, config: job.config, count: 0, runs: [] });
    const s = byKey.get(key);
    const m = store.metrics.get(id);
    s.count += 1;
    s.runs.push({ x: m ? m.episodeSteps : [], y: m ? m.episodeReturns : [] });
  }
  return [...byKey.values()].sort((a, b) => String(a.config.algo).localeCompare(String(b.config.algo))
    || a.key.localeCompare(b.key));
}

/** Plotly traces for settings; `w` is the smoothing weight. */
export function curveTraces(settings, w) {
  const labels = settingLabels(settings);
  const dashIndex = new Map();
  const traces = [];
  settings.forEach((s, i) => {
    const algo = s.config.algo;
    const k = dashIndex.get(algo) ?? 0;
    dashIndex.set(algo, k + 1);
    const color = algoColor(algo);
    const line = { color, width: 2, dash: DASHES[k % DASHES.length] };
    const name = labels[i];
    const runs = s.runs.map((r) => ({ x: r.x, y: w > 0 ? smooth(r.y, w) : r.y }));
    if (runs.length > 1) {
      const agg = aggregate(runs);
      traces.push({
        x: agg.x.concat([...agg.x].reverse()), y: agg.hi.concat([...agg.lo].reverse()),
        type: 'scatter', mode: 'lines', fill: 'toself', fillcolor: withAlpha(color, 0.15),
        line: { width: 0, color }, hoverinfo: 'skip', showlegend: false, legendgroup: s.key, name: `${name} band`,
      });
      traces.push({ x: agg.x, y: agg.mean, type: 'scatter', mode: 'lines', line, name, legendgroup: s.key,
        hovertemplate: '%{y:,.0f} at %{x:,} steps<extra>%{fullData.name}</extra>' });
    } else {
      const r = s.runs[0];
      if (w > 0) {
        traces.push({ x: r.x, y: r.y, type: 'scatter', mode: 'lines', line: { color, width: 1 }, opacity: 0.25,
          hoverinfo: 'skip', showlegend: false, legendgroup: s.key, name: `${name} raw` });
      }
      traces.push({ x: r.x, y: runs[0].y, type: 'scatter', mode: r.x.length < 3 ? 'lines+markers' : 'lines',
        line, name, legendgroup: s.key,
        hovertemplate: '%{y:,.0f} at %{x:,} steps<extra>%{fullData.name}</extra>' });
    }
  });
  return traces;
}

function layout(hasData) {
  const extra = {
    uirevision: 'curves',
    xaxis: { title: { text: 'environment steps' }, gridcolor: '#e9ecef', automargin: true, rangemode: 'tozero' },
    yaxis: { title: { text: 'episode return' }, gridcolor: '#e9ecef', automargin: true },
    margin: { l: 64, r: 12, t: 28, b: 44 },
  };
  return hasData ? baseLayout(extra) : emptyLayout('Tick jobs in the list to plot their learning curves', extra);
}

/** Draws the given traces (the benchmark calls this with synthetic runs). */
export async function drawTraces(traces) {
  const Plotly = await loadPlotly();
  const hasData = traces.some((t) => t.x.length);
  await Plotly.react(gd, traces, layout(hasData), PLOT_CONFIG);
  gd.dataset.points = String(traces.filter((t) => t.showlegend !== false).reduce((n, t) => n + t.x.length, 0));
}

async function draw() {
  scheduled = false;
  lastDraw = performance.now();
  await drawTraces(curveTraces(currentSettings(), weight));
}

export function scheduleDraw() {
  if (scheduled) return;
  scheduled = true;
  const wait = Math.max(0, MIN_INTERVAL_MS - (performance.now() - lastDraw));
  setTimeout(() => requestAnimationFrame(draw), wait);
}

export function initCurves() {
  gd = document.getElementById('curves-plot');
  const slider = document.getElementById('smoothing');
  const out = document.getElementById('smoothing-value');
  slider.addEventListener('input', () => {
    weight = Number(slider.value);
    out.textContent = weight.toFixed(2);
    scheduleDraw();
  });
  store.on('selection', scheduleDraw);
  store.on('jobs', ({ changed }) => { if (changed.length) scheduleDraw(); });
  store.on('metrics', ({ id, records }) => {
    if (store.selected.has(id) && records.some((r) => r.kind === 'episode')) scheduleDraw();
  });
  scheduleDraw();
}
