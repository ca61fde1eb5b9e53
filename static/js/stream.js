// Keeps each watched job's records complete: the history from GET .../metrics, then live records from one
// Server-Sent Events stream for all of them. Records arriving while a history is loading wait in a buffer, and
// any record at or below a job's last seq is dropped, so a reconnect neither loses nor repeats points.

import { api, listOf } from './api.js';
import { isTerminal, store } from './store.js';

let source = null;
let sourceKey = '';
const pending = new Map(); // job id -> records buffered until its history is in
const loading = new Map(); // job id -> promise of its history load

export function isLoading(id) {
  return loading.has(id);
}

export function loadHistory(id) {
  if (loading.has(id)) return loading.get(id);
  const m = store.metricsOf(id);
  const p = api.metrics(id, m.lastSeq)
    .then((data) => {
      store.addRecords(id, listOf(data, 'records'));
      m.loaded = true;
    })
    .catch(() => {})
    .finally(() => {
      loading.delete(id);
      const buffered = pending.get(id);
      pending.delete(id);
      if (buffered?.length) store.addRecords(id, buffered);
    });
  loading.set(id, p);
  return p;
}

function onRecord(rec) {
  const id = rec.job ?? rec.job_id;
  if (id === undefined) return;
  if (loading.has(id)) {
    if (!pending.has(id)) pending.set(id, []);
    pending.get(id).push(rec);
    return;
  }
  store.addRecords(id, [rec]);
  if (rec.kind === 'status') store.emit('status-record', { id, rec });
}

function parse(event) {
  try { return JSON.parse(event.data); } catch { return null; }
}

/**
 * Re-aims the stream at the jobs now watched. Live jobs come over the stream from the record after the last one
 * held (the `cursor` query, `@<rev>,<job>:<seq>,...`, docs in app/routers/events.py); ended jobs are fetched once.
 */
export function syncStream() {
  const ids = store.watched();
  const live = ids.filter((id) => !isTerminal(store.jobs.get(id))).sort();
  for (const id of ids) {
    const m = store.metricsOf(id);
    if (!m.loaded && !live.includes(id)) loadHistory(id);
  }
  const key = live.join(',');
  if (key === sourceKey) return;
  sourceKey = key;
  if (source) source.close();
  source = null;
  if (!live.length) return;
  const cursor = `@0${live.map((id) => `,${id}:${store.metricsOf(id).lastSeq}`).join('')}`;
  source = new EventSource(`/api/events?jobs=${live.map(encodeURIComponent).join(',')}`
    + `&cursor=${encodeURIComponent(cursor)}`);
  const handle = (e) => {
    const data = parse(e);
    if (!data) return;
    if (Array.isArray(data)) data.forEach(onRecord);
    else if (data.kind) onRecord(data);
  };
  source.onmessage = handle;
  source.addEventListener('metric', handle);
  source.addEventListener('job', (e) => {
    const job = parse(e);
    if (job && job.id !== undefined && store.jobs.has(job.id)) store.upsertJob(job);
  });
}

/** Jobs that ended drop off the stream; fetch their last records once. */
export function refreshFinished(ids) {
  for (const id of ids) {
    if (store.metrics.has(id)) loadHistory(id);
  }
}
