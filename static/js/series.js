// Pure functions on curves: smoothing, putting seeds on one step grid, the best average return of Table 1.

/** Exponential moving average with TensorBoard's debiasing (weight 0: raw values). */
export function smooth(values, weight) {
  const out = new Array(values.length);
  let last = 0;
  let norm = 0;
  for (let i = 0; i < values.length; i++) {
    last = last * weight + (1 - weight) * values[i];
    norm = norm * weight + (1 - weight);
    out[i] = last / norm;
  }
  return out;
}

/** Mean of each window of `n` values ending at i (the curve the paper's "average episode reward" reads). */
export function runningMean(values, n) {
  const out = new Array(values.length);
  let sum = 0;
  for (let i = 0; i < values.length; i++) {
    sum += values[i];
    if (i >= n) sum -= values[i - n];
    out[i] = sum / Math.min(i + 1, n);
  }
  return out;
}

/** Linear interpolation of (xs, ys) at each of `grid`, NaN outside [xs[0], xs[last]]; xs ascending. */
export function interpolate(xs, ys, grid) {
  const out = new Array(grid.length).fill(NaN);
  if (!xs.length) return out;
  let j = 0;
  for (let i = 0; i < grid.length; i++) {
    const g = grid[i];
    if (g < xs[0] || g > xs[xs.length - 1]) continue;
    while (j < xs.length - 2 && xs[j + 1] < g) j++;
    const x0 = xs[j];
    const x1 = xs[Math.min(j + 1, xs.length - 1)];
    const y0 = ys[j];
    const y1 = ys[Math.min(j + 1, ys.length - 1)];
    out[i] = x1 === x0 ? y1 : y0 + ((y1 - y0) * (g - x0)) / (x1 - x0);
  }
  return out;
}

/** `n` evenly spaced steps covering [lo, hi]. */
export function stepGrid(lo, hi, n) {
  if (!(hi > lo)) return [lo];
  const out = new Array(n);
  for (let i = 0; i < n; i++) out[i] = lo + ((hi - lo) * i) / (n - 1);
  return out;
}

/**
 * Seeds of one setting on a shared grid: mean, min and max over the seeds that have reached each step.
 * `runs`: [{x: steps, y: values}] with x ascending.
 */
export function aggregate(runs, points = 300) {
  const live = runs.filter((r) => r.x.length);
  if (!live.length) return { x: [], mean: [], lo: [], hi: [], n: [] };
  const lo = Math.min(...live.map((r) => r.x[0]));
  const hi = Math.max(...live.map((r) => r.x[r.x.length - 1]));
  const grid = stepGrid(lo, hi, points);
  const cols = live.map((r) => interpolate(r.x, r.y, grid));
  const out = { x: [], mean: [], lo: [], hi: [], n: [] };
  for (let i = 0; i < grid.length; i++) {
    let sum = 0;
    let n = 0;
    let mn = Infinity;
    let mx = -Infinity;
    for (const c of cols) {
      const v = c[i];
      if (Number.isNaN(v)) continue;
      sum += v; n++;
      if (v < mn) mn = v;
      if (v > mx) mx = v;
    }
    if (!n) continue;
    out.x.push(Math.round(grid[i]));
    out.mean.push(sum / n);
    out.lo.push(mn);
    out.hi.push(mx);
    out.n.push(n);
  }
  return out;
}

/**
 * Table 1's number for one setting: the curve averaged over seeds, at its best point. Each seed's curve is its
 * evaluation returns when it has them, else the mean of its last 10 episode returns.
 */
export function bestAverageReturn(seedCurves) {
  const agg = aggregate(seedCurves, 200);
  const all = Math.max(0, ...agg.n); // only steps that every seed has reached
  let best = -Infinity;
  for (let i = 0; i < agg.mean.length; i++) {
    if (agg.n[i] === all && agg.mean[i] > best) best = agg.mean[i];
  }
  return Number.isFinite(best) ? best : NaN;
}
