// The launch form, built from GET /api/algorithms (defaults, bounds and help of every field) and GET /api/envs.
// The browser does not validate: the API does, and its 422 `detail[].loc` puts each message beside its field.

import { api, ApiError, listOf } from './api.js';
import { formatBeta, formatInt } from './format.js';
import { algoLabel } from './plots.js';

// Drawn with their own widgets, in this order; everything else goes under "Advanced".
const MAIN = ['env', 'delay_mode', 'delay', 'beta', 'clip', 'steps'];
const HIDDEN = new Set(['algo', 'seed']);
const LABELS = {
  env: 'Environment', delay_mode: 'Reward delay', delay: 'Delay d (steps)', beta: 'β (KL weight)',
  clip: 'Clip c', steps: 'Steps',
};
const DELAY_MODE_LABELS = { none: 'none', sparse: 'sparse (setting 1: sum every d steps)',
  shift: 'shift (setting 2: each reward d steps late)' };

const PRESETS = {
  quick: {
    algos: ['vd-ddpg', 'ddpg'], seeds: '0', delays: '',
    values: { env: 'InvertedPendulum-v5', delay_mode: 'sparse', delay: 16, beta: 1000, clip: 0.2, steps: 10000,
      collect_steps: 1000, pretrain_steps: 2000, max_length: 64, eval_every: 2000, checkpoint_every: 2000,
      log_every: 500 },
  },
  paper: {
    // The paper ran 5 seeds; 3 keep the 30 jobs within the server's 32 per comparison.
    algos: ['vd-ddpg', 'ddpg'], seeds: '0-2', delays: '0, 16, 32, 64, 128',
    values: { env: 'HalfCheetah-v5', delay_mode: 'sparse', delay: 32, beta: 1000, clip: 0.2, steps: 1000000 },
    resetAdvanced: true,
  },
};

/** A JSON-schema property as {type, nullable, enum, min, max, exclusive bounds, help, default}. */
function describeField(name, prop, defaults) {
  const alts = prop.anyOf ?? [prop];
  const main = alts.find((a) => a.type && a.type !== 'null') ?? prop;
  return {
    name,
    type: main.type ?? (main.enum ? 'string' : 'number'),
    nullable: alts.some((a) => a.type === 'null'),
    enum: main.enum ?? prop.enum ?? null,
    min: main.minimum, max: main.maximum, xmin: main.exclusiveMinimum, xmax: main.exclusiveMaximum,
    help: prop.description ?? '',
    default: name in defaults ? defaults[name] : prop.default,
  };
}

function boundsText(f) {
  const parts = [];
  if (f.xmin !== undefined) parts.push(`> ${f.xmin}`);
  if (f.min !== undefined) parts.push(`≥ ${f.min}`);
  if (f.xmax !== undefined) parts.push(`< ${f.xmax}`);
  if (f.max !== undefined) parts.push(`≤ ${formatInt(f.max)}`);
  return parts.join(', ');
}

function h(tag, attrs = {}, ...children) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (v === undefined || v === null || v === false) continue;
    if (k === 'class') e.className = v;
    else if (k === 'text') e.textContent = v;
    else e.setAttribute(k, v === true ? '' : v);
  }
  for (const c of children) if (c) e.append(c);
  return e;
}

function parseNumber(raw, f) {
  const s = String(raw).trim();
  if (s === '') return f.nullable ? null : s; // an empty required field goes to the API, which names it
  const x = Number(s);
  return Number.isFinite(x) ? x : s;
}

/** "0-2" or "0, 1, 2" -> [0, 1, 2]; null when it does not parse. */
export function parseList(text) {
  const out = [];
  for (const part of String(text).split(',').map((p) => p.trim()).filter(Boolean)) {
    const range = part.match(/^(\d+)\s*-\s*(\d+)$/);
    if (range) {
      const [a, b] = [Number(range[1]), Number(range[2])];
      if (b < a || b - a > 100) return null;
      for (let i = a; i <= b; i++) out.push(i);
    } else if (/^-?\d+(\.\d+)?$/.test(part)) out.push(Number(part));
    else return null;
  }
  return out;
}

export class LaunchForm {
  constructor({ onLaunched }) {
    this.form = document.getElementById('launch-form');
    this.onLaunched = onLaunched;
    this.fields = new Map(); // name -> {spec, get, set, input}
    this.errors = new Map(); // name -> element
  }

  build(schema, envs) {
    this.schema = schema;
    const defaults = schema.defaults ?? {};
    const props = schema.fields ?? {};
    this.specs = Object.fromEntries(Object.entries(props).map(([n, p]) => [n, describeField(n, p, defaults)]));
    this.buildAlgos(schema.algorithms ?? ['vd-ddpg', 'ddpg']);
    const main = document.getElementById('main-fields');
    const adv = document.getElementById('advanced-fields');
    main.replaceChildren();
    adv.replaceChildren();
    for (const name of MAIN) {
      if (!this.specs[name]) continue;
      main.append(this.buildMain(name, this.specs[name], envs));
      if (name === 'delay') main.append(this.buildDelays());
    }
    main.append(this.buildSeeds());
    for (const [name, spec] of Object.entries(this.specs)) {
      if (MAIN.includes(name) || HIDDEN.has(name)) continue;
      adv.append(this.buildGeneric(spec));
    }
    this.form.addEventListener('submit', (e) => { e.preventDefault(); this.submit(); });
    this.form.addEventListener('input', () => this.updateSummary());
    for (const b of this.form.querySelectorAll('[data-preset]')) {
      b.addEventListener('click', () => this.applyPreset(b.dataset.preset));
    }
    this.updateSummary();
  }

  errorEl(name) {
    const p = h('p', { class: 'error', id: `err-${name}`, 'data-error-for': name, 'aria-live': 'polite' });
    this.errors.set(name, p);
    return p;
  }

  wrap(name, label, control, help, extraClass = '') {
    const id = `f-${name}`;
    const lab = h('label', { for: id, text: label });
    const box = h('div', { class: `field ${extraClass}`.trim(), 'data-field': name }, lab, control);
    if (help) box.append(h('p', { class: 'help', id: `help-${name}`, text: help }));
    box.append(this.errorEl(name));
    return box;
  }

  buildAlgos(algorithms) {
    const box = document.getElementById('algo-choices');
    box.replaceChildren();
    this.algoInputs = algorithms.map((a) => {
      const input = h('input', { type: 'checkbox', name: 'algos', value: a, id: `f-algo-${a}`, checked: true });
      box.append(h('label', { class: 'check', for: `f-algo-${a}` }, input, ` ${algoLabel(a)}`));
      return input;
    });
    const err = document.querySelector('[data-error-for="algo"]');
    this.errors.set('algo', err);
    this.errors.set('algos', err);
  }

  buildMain(name, spec, envs) {
    const id = `f-${name}`;
    const describedBy = `help-${name} err-${name}`;
    if (name === 'env') {
      const sel = h('select', { id, name, 'aria-describedby': describedBy });
      for (const e of envs) {
        const envId = e.id ?? e;
        const dims = e.obs_dim !== undefined ? ` (obs ${e.obs_dim}, act ${e.action_dim})` : '';
        sel.append(h('option', { value: envId, text: `${envId}${dims}` }));
      }
      sel.value = spec.default;
      this.fields.set(name, { spec, input: sel, get: () => sel.value, set: (v) => { sel.value = v; } });
      return this.wrap(name, LABELS[name], sel, '');
    }
    if (name === 'delay_mode') {
      const sel = h('select', { id, name, 'aria-describedby': describedBy });
      for (const v of spec.enum ?? ['none', 'sparse', 'shift']) {
        sel.append(h('option', { value: v, text: DELAY_MODE_LABELS[v] ?? v }));
      }
      sel.value = spec.default;
      this.fields.set(name, { spec, input: sel, get: () => sel.value, set: (v) => { sel.value = v; } });
      return this.wrap(name, LABELS[name], sel, '');
    }
    if (name === 'delay') {
      const range = h('input', { type: 'range', id, min: 0, max: 128, step: 1, value: spec.default ?? 0,
        'aria-describedby': describedBy });
      const num = h('input', { type: 'number', class: 'num', min: 0, step: 1, value: spec.default ?? 0,
        'aria-label': 'Delay d, exact value', 'aria-describedby': describedBy });
      range.addEventListener('input', () => { num.value = range.value; });
      num.addEventListener('input', () => { range.value = num.value; });
      this.fields.set(name, { spec, input: num, get: () => parseNumber(num.value, spec),
        set: (v) => { num.value = v; range.value = v; } });
      return this.wrap(name, LABELS[name], h('div', { class: 'slider-row' }, range, num),
        '0 means no delay, whatever the mode.');
    }
    if (name === 'beta') {
      const lg = Math.log10(spec.default ?? 1000);
      const range = h('input', { type: 'range', id, min: -1, max: 5, step: 0.01, value: lg,
        'aria-describedby': describedBy, 'aria-valuetext': formatBeta(spec.default ?? 1000) });
      const num = h('input', { type: 'number', class: 'num', step: 'any', value: spec.default ?? 1000,
        'aria-label': 'β, exact value', 'aria-describedby': describedBy });
      range.addEventListener('input', () => {
        const v = Number((10 ** Number(range.value)).toPrecision(2));
        num.value = v;
        range.setAttribute('aria-valuetext', formatBeta(v));
      });
      num.addEventListener('input', () => {
        const v = Number(num.value);
        if (v > 0) range.value = Math.log10(v);
      });
      this.fields.set(name, { spec, input: num, get: () => parseNumber(num.value, spec),
        set: (v) => { num.value = v; range.value = Math.log10(v); } });
      return this.wrap(name, LABELS[name], h('div', { class: 'slider-row' }, range, num),
        'Log scale, 0.1 to 100,000. Paper: 1,000.');
    }
    if (name === 'clip') {
      const range = h('input', { type: 'range', id, min: 0, max: 2, step: 0.01, value: spec.default ?? 0.2,
        'aria-describedby': describedBy });
      const num = h('input', { type: 'number', class: 'num', min: 0, step: 'any', value: spec.default ?? 0.2,
        'aria-label': 'Clip c, exact value', 'aria-describedby': describedBy });
      const none = h('input', { type: 'checkbox', id: 'f-clip-none' });
      const sync = () => { range.disabled = none.checked; num.disabled = none.checked; };
      range.addEventListener('input', () => { num.value = range.value; });
      num.addEventListener('input', () => { range.value = num.value; });
      none.addEventListener('change', sync);
      this.fields.set(name, { spec, input: num,
        get: () => (none.checked ? null : parseNumber(num.value, { ...spec, nullable: false })),
        set: (v) => { none.checked = v === null; if (v !== null) { num.value = v; range.value = v; } sync(); } });
      return this.wrap(name, LABELS[name], h('div', { class: 'slider-row' }, range, num,
        h('label', { class: 'check', for: 'f-clip-none' }, none, ' no clip')),
      'Spread of the latent draws. Paper: 0.2.');
    }
    return this.buildGeneric(spec, LABELS[name]);
  }

  buildDelays() {
    const input = h('input', { type: 'text', id: 'f-delays', placeholder: 'e.g. 0, 16, 32, 64, 128',
      inputmode: 'numeric', 'aria-describedby': 'help-delays err-delays' });
    this.delaysInput = input;
    return this.wrap('delays', 'Compare delays (optional)', input,
      'A list runs one job per d with the mode above (the delay table needs d = 0 among them).');
  }

  buildSeeds() {
    const input = h('input', { type: 'text', id: 'f-seeds', value: '0', inputmode: 'numeric',
      'aria-describedby': 'help-seeds err-seeds' });
    this.seedsInput = input;
    return this.wrap('seeds', 'Seeds', input, 'e.g. 0 or 0-4 or 0, 3, 7');
  }

  buildGeneric(spec, label) {
    const { name } = spec;
    const id = `f-${name}`;
    const describedBy = `help-${name} err-${name}`;
    const bounds = boundsText(spec);
    const help = `${spec.help}${bounds ? ` (${bounds})` : ''}`;
    let input;
    let get;
    let set;
    if (spec.enum) {
      input = h('select', { id, name, 'aria-describedby': describedBy });
      for (const v of spec.enum) input.append(h('option', { value: v, text: v }));
      get = () => input.value;
      set = (v) => { input.value = v; };
    } else if (spec.type === 'boolean') {
      input = h('input', { type: 'checkbox', id, name, 'aria-describedby': describedBy });
      get = () => input.checked;
      set = (v) => { input.checked = Boolean(v); };
    } else if (spec.type === 'integer' || spec.type === 'number') {
      input = h('input', { type: 'number', id, name, step: 'any', 'aria-describedby': describedBy,
        placeholder: spec.nullable ? 'auto' : undefined });
      get = () => parseNumber(input.value, spec);
      set = (v) => { input.value = v === null || v === undefined ? '' : v; };
    } else {
      input = h('input', { type: 'text', id, name, 'aria-describedby': describedBy,
        placeholder: spec.nullable ? 'auto' : undefined });
      get = () => (input.value === '' && spec.nullable ? null : input.value);
      set = (v) => { input.value = v ?? ''; };
    }
    set(spec.default);
    this.fields.set(name, { spec, input, get, set });
    const box = this.wrap(name, label ?? name.replaceAll('_', ' '), input, help,
      spec.type === 'boolean' ? 'field-check' : '');
    return box;
  }

  applyPreset(key) {
    const p = PRESETS[key];
    if (!p) return;
    if (p.resetAdvanced) {
      for (const [name, f] of this.fields) f.set(f.spec.default);
    }
    for (const [name, v] of Object.entries(p.values)) this.fields.get(name)?.set(v);
    for (const input of this.algoInputs) input.checked = p.algos.includes(input.value);
    this.seedsInput.value = p.seeds;
    this.delaysInput.value = p.delays;
    this.clearErrors();
    this.updateSummary();
  }

  /** The configuration: every field that differs from its default, and always the main ones. */
  values() {
    const config = {};
    for (const [name, f] of this.fields) {
      const v = f.get();
      if (MAIN.includes(name) || v !== f.spec.default) config[name] = v;
    }
    return config;
  }

  plan() {
    const algos = this.algoInputs.filter((i) => i.checked).map((i) => i.value);
    const seeds = parseList(this.seedsInput.value);
    const delays = this.delaysInput.value.trim() ? parseList(this.delaysInput.value) : null;
    return { algos, seeds, delays };
  }

  updateSummary() {
    const { algos, seeds, delays } = this.plan();
    const out = document.getElementById('launch-summary');
    if (!seeds || (delays === null && this.delaysInput.value.trim())) { out.textContent = ''; return; }
    const n = algos.length * (seeds?.length ?? 0) * (delays ? delays.length : 1);
    out.textContent = `${n} job${n === 1 ? '' : 's'}`;
  }

  clearErrors() {
    for (const e of this.errors.values()) e.textContent = '';
    for (const f of this.fields.values()) f.input.removeAttribute('aria-invalid');
    this.form.querySelectorAll('[aria-invalid]').forEach((e) => e.removeAttribute('aria-invalid'));
    document.getElementById('form-error').textContent = '';
  }

  showError(name, message) {
    const e = this.errors.get(name);
    if (!e) return false;
    e.textContent = message;
    const input = this.fields.get(name)?.input
      ?? (name === 'seeds' ? this.seedsInput : name === 'delays' ? this.delaysInput : null);
    input?.setAttribute('aria-invalid', 'true');
    return true;
  }

  async submit() {
    this.clearErrors();
    const { algos, seeds, delays } = this.plan();
    let bad = false;
    if (!seeds || !seeds.length) bad = this.showError('seeds', 'Write seeds as 0, 1, 2 or 0-4.');
    if (delays === null && this.delaysInput.value.trim()) {
      bad = this.showError('delays', 'Write delays as numbers separated by commas.');
    }
    if (!algos.length) bad = this.showError('algo', 'Pick at least one algorithm.');
    if (bad) return;
    const config = this.values();
    const button = document.getElementById('launch-submit');
    button.disabled = true;
    try {
      let jobs;
      let group = null;
      if (algos.length === 1 && seeds.length === 1 && !delays) {
        jobs = [await api.createJob({ ...config, algo: algos[0], seed: seeds[0] })];
      } else {
        const base = { ...config };
        const res = await api.createComparison({ base, algos, seeds, delays: delays ?? [config.delay] });
        jobs = listOf(res, 'jobs');
        group = res.group ?? null;
      }
      document.getElementById('launch-summary').textContent =
        `Launched ${jobs.length} job${jobs.length === 1 ? '' : 's'}${group ? ` (group ${String(group).slice(0, 8)})` : ''}.`;
      this.onLaunched(jobs);
    } catch (err) {
      this.showApiError(err);
    } finally {
      button.disabled = false;
    }
  }

  showApiError(err) {
    if (err instanceof ApiError) {
      const known = new Set([...this.fields.keys(), 'seeds', 'delays', 'algos', 'algo']);
      const byField = err.fieldErrors(known);
      let placed = 0;
      for (const [name, msg] of Object.entries(byField)) if (this.showError(name, msg)) placed++;
      if (placed) {
        const first = Object.keys(byField)[0];
        // Open "Advanced" if the first bad field lives there, and put the cursor on it.
        const box = this.form.querySelector(`[data-field="${first}"]`);
        const details = box?.closest('details.advanced');
        if (details) details.open = true;
        (this.fields.get(first)?.input ?? (first === 'seeds' ? this.seedsInput : null))?.focus();
        return;
      }
    }
    document.getElementById('form-error').textContent = err.message || String(err);
  }
}

export async function initLaunch({ onLaunched }) {
  const [schema, envs] = await Promise.all([api.algorithms(), api.envs()]);
  const form = new LaunchForm({ onLaunched });
  form.build(schema, listOf(envs, 'envs'));
  return form;
}
