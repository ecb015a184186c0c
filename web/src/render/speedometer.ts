//! A speedometer dial (SVG) for the driver's-eye view: a needle over a
//! 0–`DIAL_MAX_KMH` scale and the speed in figures. It shows the speed it is
//! given and computes nothing else.

import { clamp, kmhFromMps } from '../lib/units';

/** Full scale, km/h (the courses are driven at 30–80 km/h). */
export const DIAL_MAX_KMH = 140;
/** The scale sweeps this angle, from lower left clockwise to lower right, degrees. */
const SWEEP_DEG = 270;
/** A numbered mark every this many km/h, and a small one between. */
const MAJOR_KMH = 20;

const NS = 'http://www.w3.org/2000/svg';

function svg<K extends keyof SVGElementTagNameMap>(tag: K, attrs: Record<string, string | number>): SVGElementTagNameMap[K] {
  const el = document.createElementNS(NS, tag);
  for (const [k, v] of Object.entries(attrs)) el.setAttribute(k, String(v));
  return el;
}

/** Needle angle, degrees clockwise from straight up, for a speed in km/h (clamped to the scale). */
export function needleDeg(kmh: number): number {
  const u = clamp(Number.isFinite(kmh) ? kmh : 0, 0, DIAL_MAX_KMH) / DIAL_MAX_KMH;
  return -SWEEP_DEG / 2 + u * SWEEP_DEG;
}

export class Speedometer {
  readonly el: SVGSVGElement;
  private readonly needle: SVGLineElement;
  private readonly figures: SVGTextElement;
  private shown = NaN;

  constructor() {
    const r = 46;
    this.el = svg('svg', { viewBox: '-50 -50 100 100', class: 'speedometer', role: 'img', 'aria-label': 'speedometer' });
    this.el.append(svg('circle', { r: 48, class: 'dial-face' }));
    for (let kmh = 0; kmh <= DIAL_MAX_KMH; kmh += MAJOR_KMH / 2) {
      const major = kmh % MAJOR_KMH === 0;
      const a = (needleDeg(kmh) * Math.PI) / 180;
      const [s, c] = [Math.sin(a), -Math.cos(a)];
      const r0 = major ? r - 8 : r - 5;
      this.el.append(svg('line', { x1: s * r0, y1: c * r0, x2: s * r, y2: c * r, class: major ? 'dial-major' : 'dial-minor' }));
      if (major) {
        const t = svg('text', { x: (s * (r - 15)).toFixed(1), y: (c * (r - 15) + 3).toFixed(1), class: 'dial-label' });
        t.textContent = String(kmh);
        this.el.append(t);
      }
    }
    this.figures = svg('text', { x: 0, y: 26, class: 'dial-figures' });
    const unit = svg('text', { x: 0, y: 36, class: 'dial-unit' });
    unit.textContent = 'km/h';
    this.needle = svg('line', { x1: 0, y1: 8, x2: 0, y2: -(r - 6), class: 'dial-needle' });
    this.el.append(this.figures, unit, this.needle, svg('circle', { r: 4, class: 'dial-hub' }));
    this.set(0);
  }

  set(speed_mps: number): void {
    const kmh = kmhFromMps(speed_mps);
    const rounded = Math.round(kmh * 2) / 2;
    if (rounded === this.shown) return;
    this.shown = rounded;
    this.needle.setAttribute('transform', `rotate(${needleDeg(kmh).toFixed(2)})`);
    this.figures.textContent = Math.round(kmh).toString();
    this.el.dataset.kmh = kmh.toFixed(1);
  }
}
