// Plotly, loaded from the server (the `plotly` Python package's bundle) after the first paint, and the look
// shared by every chart.

let plotlyPromise = null;

/** Resolves with window.Plotly; the 4.8 MB bundle is fetched once, after the job list is on screen. */
export function loadPlotly() {
  if (window.Plotly) return Promise.resolve(window.Plotly);
  if (!plotlyPromise) {
    plotlyPromise = new Promise((resolve, reject) => {
      const s = document.createElement('script');
      s.src = '/vendor/plotly.min.js';
      s.async = true;
      s.onload = () => resolve(window.Plotly);
      s.onerror = () => reject(new Error('plotly.js could not be loaded from /vendor/plotly.min.js'));
      document.head.appendChild(s);
    });
  }
  return plotlyPromise;
}

// Fixed colours: the same algorithm looks the same on every chart.
export const ALGO_COLORS = { 'vd-ddpg': '#d9480f', ddpg: '#1864ab' };
export const ALGO_LABELS = { 'vd-ddpg': 'VD-DDPG', ddpg: 'DDPG' };
export const DASHES = ['solid', 'dash', 'dot', 'dashdot', 'longdash', 'longdashdot'];

export function algoColor(algo) {
  return ALGO_COLORS[algo] ?? '#495057';
}

export function algoLabel(algo) {
  return ALGO_LABELS[algo] ?? String(algo ?? '?').toUpperCase();
}

/** '#rrggbb' -> 'rgba(r,g,b,a)'. */
export function withAlpha(hex, alpha) {
  const n = parseInt(hex.slice(1), 16);
  return `rgba(${(n >> 16) & 255},${(n >> 8) & 255},${n & 255},${alpha})`;
}

export const PLOT_CONFIG = {
  displaylogo: false,
  responsive: true,
  modeBarButtonsToRemove: ['lasso2d', 'select2d', 'toImage'],
};

export function baseLayout(extra = {}) {
  return {
    margin: { l: 56, r: 12, t: 12, b: 40 },
    font: { family: 'system-ui, -apple-system, "Segoe UI", Roboto, sans-serif', size: 12, color: '#212529' },
    paper_bgcolor: 'rgba(0,0,0,0)',
    plot_bgcolor: '#fff',
    hovermode: 'closest',
    legend: { orientation: 'h', x: 0, y: 1.02, yanchor: 'bottom', font: { size: 11 } },
    xaxis: { gridcolor: '#e9ecef', zerolinecolor: '#ced4da', automargin: true },
    yaxis: { gridcolor: '#e9ecef', zerolinecolor: '#ced4da', automargin: true },
    ...extra,
  };
}

/** An empty chart with a centred note, so a panel never shows a blank box. */
export function emptyLayout(note, extra = {}) {
  return baseLayout({
    ...extra,
    xaxis: { visible: false }, yaxis: { visible: false },
    annotations: [{ text: note, showarrow: false, xref: 'paper', yref: 'paper', x: 0.5, y: 0.5,
      font: { size: 13, color: '#868e96' } }],
  });
}
