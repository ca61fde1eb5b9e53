// The delay table of finished comparisons, in the layout of the paper's Table 1: one row per algorithm, a
// column group per environment and a column per delay d; each cell the best average return (the curve
// averaged over seeds, at its best point) and, beside it, the drop against d = 0 of the same comparison.

import { bestAverageReturn, runningMean } from './series.js';
import { formatInt, formatPercent, formatSteps } from './format.js';
import { algoLabel } from './plots.js';
import { effectiveDelay, shortId } from './runs.js';
import { isTerminal, store } from './store.js';
import { isLoading, loadHistory } from './stream.js';

const ALGO_ORDER = ['vd-ddpg', 'ddpg'];
const MAX_GROUPS = 4;
const requested = new Set(); // job id|status whose full history was asked for
let root = null;
let scheduled = false;

/** One seed's curve: its evaluation returns when it has them, else the mean of its last 10 episodes. */
function seedCurve(m) {
  if (m.evals.length) return { x: m.evals.map((r) => r.step), y: m.evals.map((r) => r.return) };
  return { x: m.episodeSteps, y: runningMean(m.episodeReturns, 10) };
}

function finishedGroups() {
  const groups = new Map();
  for (const id of store.order) {
    const job = store.jobs.get(id);
    if (!job.group) continue;
    if (!groups.has(job.group)) groups.set(job.group, []);
    groups.get(job.group).push(job);
  }
  return [...groups.entries()].filter(([, jobs]) => jobs.every(isTerminal)).slice(0, MAX_GROUPS);
}

/** {envs, delays, algos, cells: Map('algo|env|d' -> {value, seeds})} for one comparison. */
export function tableOf(jobs, metricsOf) {
  const cells = new Map();
  const envs = new Set();
  const delays = new Set();
  const algos = new Set();
  const curves = new Map();
  for (const job of jobs) {
    const c = job.config ?? {};
    const { d } = effectiveDelay(c);
    const key = `${c.algo}|${c.env}|${d}`;
    envs.add(c.env);
    delays.add(d);
    algos.add(c.algo);
    const m = metricsOf(job.id);
    if (!curves.has(key)) curves.set(key, []);
    if (m) curves.get(key).push(seedCurve(m));
  }
  for (const [key, seeds] of curves) {
    cells.set(key, { value: bestAverageReturn(seeds.filter((s) => s.x.length)), seeds: seeds.length });
  }
  return {
    envs: [...envs].sort(), delays: [...delays].sort((a, b) => a - b),
    algos: [...algos].sort((a, b) => ALGO_ORDER.indexOf(a) - ALGO_ORDER.indexOf(b)), cells,
  };
}

function cellHtml(value, ref, isRef, best) {
  if (!Number.isFinite(value)) return '<td class="num">–</td>';
  let drop = '';
  if (!isRef && Number.isFinite(ref) && ref !== 0) {
    const pct = ((ref - value) / Math.abs(ref)) * 100; // the paper's "percentage of performance decrease"
    drop = pct >= 0
      ? `<span class="drop down" title="drop against d = 0">(${formatPercent(pct)}↓)</span>`
      : `<span class="drop up" title="gain against d = 0">(${formatPercent(-pct)}↑)</span>`;
  }
  const v = best ? `<strong>${formatInt(value)}</strong>` : formatInt(value);
  return `<td class="num">${v} ${drop}</td>`;
}

function escapeHtml(s) {
  return String(s).replace(/[&<>"]/g, (ch) => ({ '&': '&amp;', '<': '&lt;', '>': '&gt;', '"': '&quot;' })[ch]);
}

function groupHtml(group, jobs) {
  const t = tableOf(jobs, (id) => store.metrics.get(id));
  const c0 = jobs[0].config ?? {};
  const modes = new Set(jobs.map((j) => effectiveDelay(j.config).mode).filter((m) => m !== 'none'));
  const seeds = new Set(jobs.map((j) => j.config?.seed)).size;
  const mode = [...modes].join(', ') || 'none';
  const head1 = t.envs.map((e) => `<th colspan="${t.delays.length}" scope="colgroup">${escapeHtml(e)}</th>`).join('');
  const head2 = t.envs.map(() => t.delays.map((d) => `<th scope="col">d = ${d}</th>`).join('')).join('');
  const rows = t.algos.map((a) => {
    const cells = t.envs.map((e) => {
      const ref = t.cells.get(`${a}|${e}|0`)?.value;
      return t.delays.map((d) => {
        const v = t.cells.get(`${a}|${e}|${d}`)?.value;
        const bestInCol = Math.max(...t.algos.map((b) => t.cells.get(`${b}|${e}|${d}`)?.value ?? -Infinity));
        return cellHtml(v, ref, d === 0, t.algos.length > 1 && v === bestInCol);
      }).join('');
    }).join('');
    return `<tr><th scope="row">${algoLabel(a)}</th>${cells}</tr>`;
  }).join('');
  return `<figure class="table-group" data-group="${escapeHtml(group)}"><figcaption>Comparison ${escapeHtml(shortId(group))}: reward delay “${escapeHtml(mode)}”, ${seeds} seed${seeds === 1 ? '' : 's'},
    ${formatSteps(c0.steps)} steps. Best average return (drop against d = 0).</figcaption>
    <table><thead><tr><th rowspan="2" scope="col">Algorithm</th>${head1}</tr><tr>${head2}</tr></thead>
    <tbody>${rows}</tbody></table></figure>`;
}

function render() {
  scheduled = false;
  const groups = finishedGroups();
  const loads = [];
  for (const [, jobs] of groups) {
    for (const job of jobs) {
      const tag = `${job.id}|${job.status}`;
      if (!requested.has(tag)) {
        requested.add(tag);
        loads.push(loadHistory(job.id));
      }
    }
  }
  if (loads.length) {
    Promise.all(loads).then(schedule);
  }
  // A group's table waits until every one of its jobs' records is in, so a cell never shows a partial figure.
  const ready = groups.filter(([, jobs]) => jobs.every((j) => store.metrics.get(j.id)?.loaded && !isLoading(j.id)));
  root.innerHTML = ready.length ? ready.map(([g, jobs]) => groupHtml(g, jobs)).join('')
    : '<p class="hint empty">No finished comparison yet. Launch several delays (e.g. 0, 16, 32) with both '
      + 'algorithms; the table appears when all of its jobs have ended.</p>';
}

function schedule() {
  if (scheduled) return;
  scheduled = true;
  setTimeout(render, 300);
}

export function initDelayTable() {
  root = document.getElementById('delay-table');
  store.on('jobs', ({ changed }) => { if (changed.length) schedule(); });
  store.on('metrics', ({ id }) => {
    const job = store.jobs.get(id);
    if (job?.group && isTerminal(job)) schedule();
  });
  render();
}
