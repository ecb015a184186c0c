//! The steering-wheel widget: the wheel drawn at its actual angle, the
//! driver's hand angle as a marker on the rim, the expert's angle as a ghost
//! spoke, and the guidance torque as an arc arrow along the rim whose
//! direction is the torque's sign (left = counter-clockwise) and whose
//! length is |τ| / τ_max. Wheel angle positive = left = counter-clockwise on
//! screen.

import { ctx2d, fitCanvas } from './canvas';
import { clamp } from '../lib/units';

/** The widget's colours (the legend beside it shows the same). */
export const WHEEL_COLORS = {
  wheel: '#f0b429',
  hand: '#58a6ff',
  expert: '#2ecc71',
  /** Guidance pulling left (positive torque, counter-clockwise). */
  pullLeft: '#ff7b72',
  /** Guidance pulling right (negative torque, clockwise). */
  pullRight: '#d2a8ff',
} as const;

export interface WheelView {
  wheel_angle_rad: number;
  hand_angle_rad: number | null;
  expert_angle_rad: number | null;
  guidance_torque_nm: number;
  torque_max_nm: number;
}

export class WheelRenderer {
  private readonly ctx: CanvasRenderingContext2D;

  constructor(private readonly canvas: HTMLCanvasElement) {
    this.ctx = ctx2d(canvas);
  }

  /** Screen centre and radius, CSS px (for pointer dragging). */
  geometry(): { cx: number; cy: number; r: number } {
    const w = this.canvas.clientWidth;
    const hgt = this.canvas.clientHeight;
    return { cx: w / 2, cy: hgt / 2, r: Math.min(w, hgt) * 0.36 };
  }

  draw(v: WheelView): void {
    const { dpr } = fitCanvas(this.canvas);
    const c = this.ctx;
    const { cx, cy, r } = this.geometry();
    c.setTransform(dpr, 0, 0, dpr, 0, 0);
    c.clearRect(0, 0, this.canvas.clientWidth, this.canvas.clientHeight);

    // Expert ghost: a translucent wheel top marker.
    if (v.expert_angle_rad != null) {
      c.save();
      c.translate(cx, cy);
      c.rotate(-v.expert_angle_rad);
      c.strokeStyle = 'rgba(46, 204, 113, 0.55)';
      c.lineWidth = 10;
      c.lineCap = 'round';
      c.beginPath();
      c.arc(0, 0, r, -Math.PI / 2 - 0.18, -Math.PI / 2 + 0.18);
      c.stroke();
      c.lineWidth = 4;
      c.beginPath();
      c.moveTo(0, 0);
      c.lineTo(0, -r);
      c.stroke();
      c.restore();
    }

    // The wheel at its actual angle.
    c.save();
    c.translate(cx, cy);
    c.rotate(-v.wheel_angle_rad);
    c.strokeStyle = '#2b2f36';
    c.lineWidth = r * 0.16;
    c.beginPath();
    c.arc(0, 0, r, 0, Math.PI * 2);
    c.stroke();
    c.strokeStyle = '#3d434c';
    c.lineWidth = r * 0.1;
    c.beginPath();
    c.moveTo(-r, 0);
    c.lineTo(r, 0);
    c.moveTo(0, 0);
    c.lineTo(0, r);
    c.stroke();
    c.fillStyle = '#2b2f36';
    c.beginPath();
    c.arc(0, 0, r * 0.22, 0, Math.PI * 2);
    c.fill();
    // Top-dead-centre mark.
    c.strokeStyle = WHEEL_COLORS.wheel;
    c.lineWidth = r * 0.16;
    c.beginPath();
    c.arc(0, 0, r, -Math.PI / 2 - 0.07, -Math.PI / 2 + 0.07);
    c.stroke();
    c.restore();

    // Hand: a dot on the rim where the driver's hand holds it.
    if (v.hand_angle_rad != null) {
      const a = -Math.PI / 2 - v.hand_angle_rad;
      c.fillStyle = WHEEL_COLORS.hand;
      c.strokeStyle = '#fff';
      c.lineWidth = 2;
      c.beginPath();
      c.arc(cx + Math.cos(a) * r, cy + Math.sin(a) * r, r * 0.1, 0, Math.PI * 2);
      c.fill();
      c.stroke();
    }

    // Guidance torque: an arc arrow outside the rim, from the top, toward the pull.
    const u = v.torque_max_nm > 0 ? clamp(v.guidance_torque_nm / v.torque_max_nm, -1, 1) : 0;
    if (Math.abs(u) > 0.01) {
      const R = r * 1.3;
      const start = -Math.PI / 2;
      const sweep = -u * (Math.PI * 0.75); // positive torque = left = CCW = decreasing canvas angle
      const end = start + sweep;
      c.strokeStyle = u > 0 ? WHEEL_COLORS.pullLeft : WHEEL_COLORS.pullRight;
      c.fillStyle = c.strokeStyle;
      c.lineWidth = 4 + 6 * Math.abs(u);
      c.lineCap = 'round';
      c.beginPath();
      c.arc(cx, cy, R, Math.min(start, end), Math.max(start, end));
      c.stroke();
      // Arrow head at the end, pointing along the sweep.
      const ex = cx + Math.cos(end) * R;
      const ey = cy + Math.sin(end) * R;
      const dir = end + (sweep > 0 ? Math.PI / 2 : -Math.PI / 2);
      const s = 10 + 6 * Math.abs(u);
      c.beginPath();
      c.moveTo(ex + Math.cos(dir) * s, ey + Math.sin(dir) * s);
      c.lineTo(ex + Math.cos(dir + 2.5) * s, ey + Math.sin(dir + 2.5) * s);
      c.lineTo(ex + Math.cos(dir - 2.5) * s, ey + Math.sin(dir - 2.5) * s);
      c.closePath();
      c.fill();
    }
  }

  /** Wheel-frame angle (positive = CCW = left) of a pointer at CSS (x, y). */
  pointerAngle(x: number, y: number): number {
    const { cx, cy } = this.geometry();
    // Angle from the top, counter-clockwise positive.
    return Math.atan2(-(x - cx), -(y - cy));
  }
}
