// What a job is, in words: its setting (the configuration without the seed) and a short label.

import { algoLabel } from './plots.js';

// Fields that do not change what is learnt; seeds of one setting may differ in them.
const BOOKKEEPING = new Set(['seed', 'eval_every', 'eval_episodes', 'checkpoint_every', 'log_every',
  'probe_every', 'probe_samples', 'threads', 'steps']);

export function effectiveDelay(config) {
  const d = Number(config?.delay ?? 0);
  const mode = config?.delay_mode ?? 'none';
  return mode === 'none' || d === 0 ? { mode: 'none', d: 0 } : { mode, d };
}

export function delayLabel(config) {
  const { mode, d } = effectiveDelay(config);
  return mode === 'none' ? 'no delay' : `${mode} d=${d}`;
}

/** The key that groups seeds of one setting. */
export function settingKey(config) {
  const c = { ...(config ?? {}) };
  for (const k of BOOKKEEPING) delete c[k];
  const { mode, d } = effectiveDelay(config);
  c.delay_mode = mode;
  c.delay = d;
  return JSON.stringify(Object.keys(c).sort().map((k) => [k, c[k]]));
}

export function shortId(id) {
  const s = String(id);
  return s.length > 8 ? s.slice(0, 8) : s;
}

export function jobTitle(job) {
  const c = job.config ?? {};
  return `${algoLabel(c.algo)} · ${c.env ?? '?'}`;
}

/**
 * Labels for several settings that name only what differs between them (plus the algorithm), e.g.
 * "VD-DDPG · sparse d=32 · 3 seeds".
 */
export function settingLabels(settings) {
  const describe = {
    env: (c) => c.env,
    delay: (c) => delayLabel(c),
    beta: (c) => `β=${c.beta}`,
    clip: (c) => (c.clip === null ? 'no clip' : `c=${c.clip}`),
    max_length: (c) => `L=${c.max_length}`,
  };
  const varying = Object.keys(describe).filter(
    (k) => new Set(settings.map((s) => describe[k](s.config))).size > 1);
  if (!varying.includes('env')) varying.unshift('env');
  return settings.map((s) => {
    const parts = [algoLabel(s.config.algo), ...varying.map((k) => describe[k](s.config))];
    if (!varying.includes('delay')) parts.push(delayLabel(s.config));
    parts.push(s.count > 1 ? `${s.count} seeds` : `seed ${s.config.seed ?? 0}`);
    return parts.join(' · ');
  });
}
