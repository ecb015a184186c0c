//! From a wheel's raw steering axis to the rim's angle and rate.
//!
//! The HID X axis grows to the right (clockwise); drivecoach's angles are
//! positive to the left (anticlockwise), so the sign flips. The axis spans
//! the rotation range (lock to lock) linearly, centre in the middle of its
//! logical range. The rate is a low-passed finite difference of angles
//! (`RATE_FILTER_TAU_S`): the D term of the law needs it, and a raw
//! difference of quantised angles at 1 kHz is mostly noise.
//!
//! Pure: numbers in, numbers out; the caller passes the time.

import { radFromDeg } from '../lib/units';

/** The default rotation range, degrees (lock to lock; 900° is the common road-car setting). */
export const DEFAULT_RANGE_DEG = 900;
/** The rotation ranges accepted, degrees. */
export const MIN_RANGE_DEG = 40;
export const MAX_RANGE_DEG = 1080;

/**
 * Time constant of the rate filter, s: a cut-off near 32 Hz. Each ms of lag
 * in the D term eats phase margin of the rim's loop (with the page's own
 * report latency, 10 ms let a light rim limit-cycle in tests); one count of
 * a 16-bit axis at 900° (0.24 mrad) in 2 ms still becomes only 0.035 rad/s
 * (0.08 N·m through the D gain), a 14-bit axis four times that.
 */
export const RATE_FILTER_TAU_S = 0.005;
/** A gap between samples longer than this restarts the rate (a stall is not a velocity), s. */
export const RATE_MAX_GAP_S = 0.1;

/** The rim angle, rad (positive = left), of a raw axis value on a `rangeDeg` lock-to-lock wheel. */
export function angleFromAxis(raw: number, logicalMin: number, logicalMax: number, rangeDeg: number): number {
  const half = (logicalMax - logicalMin) / 2;
  if (!(half > 0) || !Number.isFinite(raw)) return NaN;
  const centre = logicalMin + half;
  const u = Math.min(1, Math.max(-1, (raw - centre) / half));
  return -u * radFromDeg(rangeDeg / 2);
}

/** The raw axis value of a rim angle (the inverse of `angleFromAxis`, unrounded). */
export function axisFromAngle(angle_rad: number, logicalMin: number, logicalMax: number, rangeDeg: number): number {
  const half = (logicalMax - logicalMin) / 2;
  return logicalMin + half - (angle_rad / radFromDeg(rangeDeg / 2)) * half;
}

/** A range the user typed, made safe: whole degrees within the limits, else the default. */
export function sanitizeRange(rangeDeg: number): number {
  if (!Number.isFinite(rangeDeg)) return DEFAULT_RANGE_DEG;
  return Math.min(MAX_RANGE_DEG, Math.max(MIN_RANGE_DEG, Math.round(rangeDeg)));
}

/** The rim's rate from successive angles: a first-order low-pass of the finite difference. */
export class RateFilter {
  private last: { angle_rad: number; t_s: number } | null = null;
  private rate = 0;

  /** The rate after a sample at `t_s`, rad/s; the step since the previous one is `dt_s` (0 for the first). */
  sample(angle_rad: number, t_s: number): { rate_radps: number; dt_s: number } {
    if (!Number.isFinite(angle_rad) || !Number.isFinite(t_s)) return { rate_radps: NaN, dt_s: 0 };
    const prev = this.last;
    if (prev === null || t_s - prev.t_s > RATE_MAX_GAP_S || t_s < prev.t_s) {
      this.last = { angle_rad, t_s };
      this.rate = 0;
      return { rate_radps: 0, dt_s: prev === null || t_s < prev.t_s ? 0 : t_s - prev.t_s };
    }
    const dt = t_s - prev.t_s;
    if (dt <= 0) return { rate_radps: this.rate, dt_s: 0 };
    const raw = (angle_rad - prev.angle_rad) / dt;
    this.rate += (dt / (RATE_FILTER_TAU_S + dt)) * (raw - this.rate);
    this.last = { angle_rad, t_s };
    return { rate_radps: this.rate, dt_s: dt };
  }

  reset(): void {
    this.last = null;
    this.rate = 0;
  }
}
