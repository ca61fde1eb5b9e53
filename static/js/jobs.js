// The job list: status, progress (steps, steps/s, ETA), stop / resume / delete, comparison badges, demo marks.
// Rows are kept per job and updated in place, so keyboard focus survives the refreshes.

import { api } from './api.js';
import { formatBeta, formatDuration, formatInt, formatSteps } from './format.js';
import { algoColor } from './plots.js';
import { delayLabel, jobTitle, shortId } from './runs.js';
import { isReadonly, isTerminal, store } from './store.js';

const STOPPABLE = new Set(['queued', 'running']);
const RESUMABLE = new Set(['stopped', 'interrupted', 'failed']);
const rows = new Map();
let list = null;
let onAction = () => {};

function groupColor(group) {
  let h = 0;
  for (const ch of String(group)) h = (h * 31 + ch.charCodeAt(0)) >>> 0;
  return `hsl(${h % 360} 55% 42%)`;
}

function el(tag, attrs = {}, ...children) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (k === 'class') e.className = v;
    else if (k === 'text') e.textContent = v;
    else if (k.startsWith('on')) e.addEventListener(k.slice(2), v);
    else e.setAttribute(k, v);
  }
  for (const c of children) if (c) e.append(c);
  return e;
}

function makeRow(id) {
  const li = el('li', { class: 'job', 'data-job': id });
  const check = el('input', { type: 'checkbox', class: 'job-plot' });
  check.addEventListener('change', () => store.setSelected(id, check.checked));
  const name = el('button', { type: 'button', class: 'job-name link' });
  name.addEventListener('click', () => store.setFocus(id));
  const checkLabel = el('label', { class: 'job-check' }, check, el('span', { class: 'sr-only' }));
  const swatch = el('span', { class: 'swatch', 'aria-hidden': 'true' });
  const status = el('span', { class: 'badge status' });
  const badges = el('span', { class: 'badges' });
  const detail = el('span', { class: 'job-detail' });
  const bar = el('div', { class: 'bar', role: 'progressbar', 'aria-valuemin': '0', 'aria-valuemax': '100' },
    el('span', { class: 'bar-fill' }));
  const progress = el('span', { class: 'job-progress' });
  const stop = el('button', { type: 'button', class: 'small act-stop', text: 'Stop' });
  const resume = el('button', { type: 'button', class: 'small act-resume', text: 'Resume' });
  const del = el('button', { type: 'button', class: 'small danger act-delete', text: 'Delete' });
  stop.addEventListener('click', () => act(id, 'stop'));
  resume.addEventListener('click', () => act(id, 'resume'));
  del.addEventListener('click', () => {
    // Two clicks: the first arms the button, so a stray click never deletes a run.
    if (del.dataset.armed) act(id, 'delete');
    else {
      del.dataset.armed = '1';
      del.textContent = 'Confirm delete';
      setTimeout(() => { delete del.dataset.armed; del.textContent = 'Delete'; }, 4000);
    }
  });
  const actions = el('span', { class: 'job-actions' }, stop, resume, del);
  const message = el('div', { class: 'job-message error', role: 'alert' });
  li.append(el('div', { class: 'job-head' }, checkLabel, swatch, name, status),
    el('div', { class: 'job-meta' }, detail, badges), bar,
    el('div', { class: 'job-foot' }, progress, actions), message);
  const row = { li, check, name, swatch, status, badges, detail, bar, progress, stop, resume, del, message, checkLabel };
  rows.set(id, row);
  return row;
}

async function act(id, what) {
  const row = rows.get(id);
  row.message.textContent = '';
  delete row.message.dataset.fromAction;
  try {
    if (what === 'stop') await api.stopJob(id);
    else if (what === 'resume') await api.resumeJob(id);
    else if (what === 'delete') await api.deleteJob(id);
  } catch (err) {
    row.message.textContent = err.message;
    row.message.dataset.fromAction = '1';
    setTimeout(() => { delete row.message.dataset.fromAction; }, 8000);
  }
  onAction();
}

function updateRow(row, job) {
  const c = job.config ?? {};
  const title = `${jobTitle(job)} · seed ${c.seed ?? 0}`;
  row.name.textContent = jobTitle(job);
  row.name.title = `Explore ${title} (job ${job.id})`;
  row.swatch.style.background = algoColor(c.algo);
  row.checkLabel.querySelector('.sr-only').textContent = `Plot ${title}`;
  row.check.checked = store.selected.has(job.id);
  row.li.classList.toggle('focused', store.focus === job.id);
  row.name.setAttribute('aria-pressed', String(store.focus === job.id));

  row.status.className = `badge status status-${job.status}`;
  row.status.textContent = job.status;
  row.status.title = job.error ?? '';
  const badges = [];
  if (job.group && !(isReadonly(job) && job.group === 'demo')) {
    const g = el('span', { class: 'badge group', text: shortId(job.group),
      title: `comparison ${job.group}` });
    g.style.background = groupColor(job.group);
    badges.push(g);
  }
  if (isReadonly(job)) badges.push(el('span', { class: 'badge demo', text: 'read-only demo' }));
  row.badges.replaceChildren(...badges);

  const beta = job.control?.beta ?? c.beta;
  const clip = job.control && 'clip' in job.control ? job.control.clip : c.clip;
  row.detail.textContent = `seed ${c.seed ?? 0} · ${delayLabel(c)} · β ${formatBeta(beta)}`
    + ` · c ${clip === null ? 'no clip' : clip ?? '–'}`;
  row.detail.title = `${row.detail.textContent} · job ${job.id}`;

  const p = job.progress ?? {};
  const step = Number(p.step ?? 0);
  const total = Number(p.total ?? c.steps ?? 0);
  const frac = total > 0 ? Math.min(1, step / total) : 0;
  row.bar.firstChild.style.width = `${(frac * 100).toFixed(1)}%`;
  row.bar.setAttribute('aria-valuenow', String(Math.round(frac * 100)));
  row.bar.setAttribute('aria-label', `${title}: ${Math.round(frac * 100)}% done`);
  const sps = Number(p.sps);
  const parts = [`${formatSteps(step)} / ${formatSteps(total)} steps`];
  if (job.status === 'running' && sps > 0) {
    parts.push(`${formatInt(sps)} steps/s`);
    const eta = Number.isFinite(p.eta_s) ? p.eta_s : (total - step) / sps;
    // Whole minutes beyond 90 s: an ETA is an estimate, and the row stays on one line.
    parts.push(`ETA ${formatDuration(eta >= 90 && eta < 3600 ? Math.round(eta / 60) * 60 : eta)}`);
  }
  row.progress.textContent = parts.join(' · ');
  row.progress.title = row.progress.textContent;

  // A failed run says why (the first line of the service's message); an action's own error wins.
  if (!row.message.dataset.fromAction) {
    row.message.textContent = job.status === 'failed' && job.error ? String(job.error).split('\n')[0].slice(0, 160) : '';
  }
  const ro = isReadonly(job);
  row.stop.hidden = ro || !STOPPABLE.has(job.status);
  row.resume.hidden = ro || !RESUMABLE.has(job.status);
  row.del.hidden = ro || !(isTerminal(job) || job.status === 'queued');
}

export function renderJobs() {
  const ids = store.order;
  for (const [id, row] of rows) {
    if (!store.jobs.has(id)) {
      row.li.remove();
      rows.delete(id);
    }
  }
  let prev = null;
  for (const id of ids) {
    const row = rows.get(id) ?? makeRow(id);
    updateRow(row, store.jobs.get(id));
    const want = prev ? prev.nextSibling : list.firstChild;
    if (want !== row.li) list.insertBefore(row.li, want);
    prev = row.li;
  }
  const n = ids.length;
  const running = ids.filter((id) => store.jobs.get(id).status === 'running').length;
  document.getElementById('jobs-count').textContent = n ? `${n} jobs, ${running} running` : '';
  if (!n) list.replaceChildren(el('li', { class: 'empty hint', text: 'No jobs yet: launch one above.' }));
  else list.querySelector('.empty')?.remove();
}

export function initJobs({ refresh }) {
  list = document.getElementById('job-list');
  onAction = refresh;
  store.on('jobs', renderJobs);
  store.on('selection', renderJobs);
  store.on('focus', renderJobs);
}
