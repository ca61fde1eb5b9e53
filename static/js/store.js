// The page's state: jobs from the server, which are plotted and which is explored, and each job's metric records.

const TERMINAL = new Set(['completed', 'stopped', 'failed', 'interrupted']);

export function isTerminal(job) {
  return TERMINAL.has(job?.status);
}

export function isReadonly(job) {
  return Boolean(job?.read_only || job?.readonly || job?.demo);
}

/** One job's records, split by kind, in seq order. */
export class JobMetrics {
  constructor() {
    this.lastSeq = 0;
    this.episodeSteps = [];
    this.episodeReturns = [];
    this.train = [];
    this.control = [];
    this.evals = [];
    this.values = [];
    this.checkpoints = [];
    this.status = [];
    this.loaded = false; // the history up to lastSeq has been fetched
  }

  /** Adds the records not yet held; returns those that were new. */
  add(records) {
    const fresh = [];
    for (const r of records) {
      if (!(r.seq > this.lastSeq)) continue;
      this.lastSeq = r.seq;
      fresh.push(r);
      switch (r.kind) {
        case 'episode':
          this.episodeSteps.push(r.step);
          this.episodeReturns.push(r.return);
          break;
        case 'train': this.train.push(r); break;
        case 'control': this.control.push(r); break;
        case 'eval': this.evals.push(r); break;
        case 'value': this.values.push(r); break;
        case 'checkpoint': this.checkpoints.push(r.step); break;
        case 'status': this.status.push(r); break;
        default: break;
      }
    }
    return fresh;
  }
}

class Store extends EventTarget {
  constructor() {
    super();
    this.jobs = new Map();
    this.order = [];
    this.selected = new Set();
    this.focus = null;
    this.metrics = new Map();
    this.schema = null;
    this.envs = [];
  }

  emit(type, detail) {
    this.dispatchEvent(new CustomEvent(type, { detail }));
  }

  on(type, fn) {
    this.addEventListener(type, (e) => fn(e.detail));
  }

  setJobs(list) {
    const changed = [];
    const ended = [];
    const seen = new Set();
    for (const job of list) {
      seen.add(job.id);
      const old = this.jobs.get(job.id);
      if (!old || old.status !== job.status) changed.push(job.id);
      if (old && !isTerminal(old) && isTerminal(job)) ended.push(job.id);
      this.jobs.set(job.id, job);
    }
    for (const id of [...this.jobs.keys()]) {
      if (!seen.has(id)) {
        this.jobs.delete(id);
        this.metrics.delete(id);
        this.selected.delete(id);
        if (this.focus === id) this.focus = null;
        changed.push(id);
      }
    }
    // Newest first; jobs created together (a comparison) keep the server's order.
    const index = new Map(list.map((j, i) => [j.id, i]));
    this.order = [...list].sort((a, b) => newestFirst(a, b) || index.get(a.id) - index.get(b.id)).map((j) => j.id);
    this.emit('jobs', { changed, ended });
  }

  upsertJob(job) {
    const list = [...this.jobs.values()].filter((j) => j.id !== job.id);
    list.push(job);
    this.setJobs(list);
  }

  metricsOf(id) {
    let m = this.metrics.get(id);
    if (!m) {
      m = new JobMetrics();
      this.metrics.set(id, m);
    }
    return m;
  }

  addRecords(id, records) {
    if (!this.jobs.has(id)) return;
    const fresh = this.metricsOf(id).add(records);
    if (fresh.length) this.emit('metrics', { id, records: fresh });
  }

  setSelected(id, on) {
    if (on) this.selected.add(id); else this.selected.delete(id);
    this.emit('selection', {});
  }

  setFocus(id) {
    if (this.focus === id) return;
    this.focus = id;
    this.emit('focus', { id });
  }

  /** Jobs whose metrics the page needs: plotted, explored. */
  watched() {
    const ids = new Set(this.selected);
    if (this.focus) ids.add(this.focus);
    return [...ids].filter((id) => this.jobs.has(id));
  }
}

function newestFirst(a, b) {
  const ta = a.created ?? 0;
  const tb = b.created ?? 0;
  // Within a second counts as "together": a comparison's jobs are created in one request.
  return Math.abs(ta - tb) < 1 ? 0 : tb - ta;
}

export const store = new Store();
