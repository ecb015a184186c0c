//! A small SVG chart of means with 95 % confidence intervals as error bars
//! (a group's baseline, post-test and retention). The intervals are the
//! server's; `ciRange` only picks the axis.

import type { Estimate } from '../api/types';

export interface CiBar {
  label: string;
  ci: Estimate | null;
}

const SVG = 'http://www.w3.org/2000/svg';
const W = 320;
const H = 190;
const PAD = { left: 44, right: 12, top: 26, bottom: 30 };

/** The y axis: from 0 (or below, for a negative lower end) to the largest upper end, at least `minHi`. */
export function ciRange(bars: readonly CiBar[], minHi = 1): [number, number] {
  let lo = 0;
  let hi = minHi;
  for (const b of bars) {
    if (!b.ci) continue;
    for (const v of [b.ci.lo, b.ci.hi, b.ci.mean]) {
      if (!Number.isFinite(v)) continue;
      lo = Math.min(lo, v);
      hi = Math.max(hi, v);
    }
  }
  return [lo, hi];
}

function el<K extends keyof SVGElementTagNameMap>(tag: K, attrs: Record<string, string | number>, text?: string): SVGElementTagNameMap[K] {
  const e = document.createElementNS(SVG, tag);
  for (const [k, v] of Object.entries(attrs)) e.setAttribute(k, String(v));
  if (text != null) e.textContent = text;
  return e;
}

/**
 * Means as dots with their interval as a bar; `scale` multiplies the values
 * for display (100 for a rate in %), `clamp` bounds the axis (a rate's [0, 1]).
 */
export function ciChart(title: string, bars: readonly CiBar[], opts: { scale?: number; unit?: string; clamp?: [number, number]; minHi?: number } = {}): SVGSVGElement {
  const scale = opts.scale ?? 1;
  let [lo, hi] = ciRange(bars, opts.minHi ?? 1);
  if (opts.clamp) {
    lo = Math.max(opts.clamp[0], lo);
    hi = Math.min(opts.clamp[1], hi);
  }
  if (hi <= lo) hi = lo + 1;
  const y = (v: number) => PAD.top + (1 - (Math.min(hi, Math.max(lo, v)) - lo) / (hi - lo)) * (H - PAD.top - PAD.bottom);
  const step = (W - PAD.left - PAD.right) / Math.max(1, bars.length);
  const svg = el('svg', { viewBox: `0 0 ${W} ${H}`, width: W, height: H, class: 'ci-chart', role: 'img', 'aria-label': title });
  svg.append(el('text', { x: PAD.left, y: 14, class: 'ci-title' }, title));
  for (const v of [lo, (lo + hi) / 2, hi]) {
    svg.append(el('line', { x1: PAD.left, x2: W - PAD.right, y1: y(v), y2: y(v), class: 'ci-grid' }));
    svg.append(el('text', { x: PAD.left - 6, y: y(v) + 4, class: 'ci-tick', 'text-anchor': 'end' }, `${(v * scale).toFixed(v * scale >= 10 || v === 0 ? 0 : 1)}${opts.unit ?? ''}`));
  }
  bars.forEach((b, i) => {
    const cx = PAD.left + step * (i + 0.5);
    svg.append(el('text', { x: cx, y: H - 10, class: 'ci-tick', 'text-anchor': 'middle' }, b.label));
    if (!b.ci) {
      svg.append(el('text', { x: cx, y: (PAD.top + H - PAD.bottom) / 2, class: 'ci-none', 'text-anchor': 'middle' }, 'no data'));
      return;
    }
    const g = el('g', { class: 'ci-bar', 'data-label': b.label, 'data-n': b.ci.n });
    g.append(el('line', { x1: cx, x2: cx, y1: y(b.ci.lo), y2: y(b.ci.hi), class: 'ci-whisker' }));
    for (const v of [b.ci.lo, b.ci.hi]) g.append(el('line', { x1: cx - 7, x2: cx + 7, y1: y(v), y2: y(v), class: 'ci-whisker' }));
    g.append(el('circle', { cx, cy: y(b.ci.mean), r: 4.5, class: 'ci-mean' }));
    g.append(el('title', {}, `${b.label}: ${(b.ci.mean * scale).toFixed(2)} [${(b.ci.lo * scale).toFixed(2)}, ${(b.ci.hi * scale).toFixed(2)}], n ${b.ci.n}`));
    svg.append(g);
  });
  return svg;
}
