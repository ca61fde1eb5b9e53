// Numbers for people: thousands separators, short step counts, durations in words.

const int = new Intl.NumberFormat('en-US', { maximumFractionDigits: 0 });

export function formatInt(x) {
  return Number.isFinite(x) ? int.format(x) : '–';
}

/** 1234 -> "1.2k", 1_000_000 -> "1M". */
export function formatSteps(x) {
  if (!Number.isFinite(x)) return '–';
  const a = Math.abs(x);
  if (a >= 1e6) return `${trim((x / 1e6).toFixed(a >= 1e7 ? 0 : 2))}M`;
  if (a >= 1e3) return `${trim((x / 1e3).toFixed(a >= 1e4 ? 0 : 1))}k`;
  return int.format(x);
}

function trim(s) {
  return s.includes('.') ? s.replace(/\.?0+$/, '') : s;
}

/** A value such as a return or a loss: three significant digits, separators for big ones. */
export function formatNumber(x, digits = 3) {
  if (x === null || x === undefined || !Number.isFinite(x)) return '–';
  const a = Math.abs(x);
  if (a >= 1000) return int.format(x);
  if (a === 0) return '0';
  if (a < 1e-3 || a >= 1e6) return x.toExponential(digits - 1);
  return trim(x.toPrecision(digits));
}

/** Seconds in words; `fine` writes short times as "85 ms" or "1.3 s". */
export function formatDuration(seconds, fine = false) {
  if (!Number.isFinite(seconds) || seconds < 0) return '–';
  if (fine && seconds < 1) return `${Math.round(seconds * 1000)} ms`;
  if (fine && seconds < 10) return `${seconds.toFixed(1)} s`;
  if (seconds < 60) return `${Math.round(seconds)} s`;
  if (seconds < 3600) {
    const m = Math.floor(seconds / 60);
    const s = Math.round(seconds % 60);
    return s ? `${m} min ${s} s` : `${m} min`;
  }
  const h = Math.floor(seconds / 3600);
  const m = Math.round((seconds % 3600) / 60);
  return m ? `${h} h ${m} min` : `${h} h`;
}

export function formatPercent(x) {
  return Number.isFinite(x) ? `${Math.round(x)}%` : '–';
}

/** Beta spans decades: 0.1 .. 100000 shown as people write them. */
export function formatBeta(x) {
  if (!Number.isFinite(x)) return '–';
  if (x >= 1) return int.format(Math.round(x * 100) / 100);
  return trim(x.toPrecision(2));
}
