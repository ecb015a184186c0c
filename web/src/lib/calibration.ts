//! Gamepad / wheel axis calibration: the raw axis values recorded with the
//! wheel held at centre, full left and full right map to a normalised
//! steering axis in [−1, 1], positive = left (the project's sign), with a
//! small dead zone around the centre. Pedal axes are calibrated from their
//! released and pressed values.

import { clamp } from './units';

export interface AxisCalibration {
  /** Index into `Gamepad.axes`. */
  axis: number;
  center: number;
  /** Raw value at full left lock. */
  left: number;
  /** Raw value at full right lock. */
  right: number;
  /** Fraction of each half treated as centre, in [0, 0.5). */
  deadzone: number;
}

export interface PedalCalibration {
  axis: number;
  released: number;
  pressed: number;
}

export type CalibrationError = 'same_values' | 'left_right_same_side';

/** Builds a steering calibration from the three captured values, or says why it cannot. */
export function makeAxisCalibration(
  axis: number,
  center: number,
  left: number,
  right: number,
  deadzone = 0.02,
): AxisCalibration | CalibrationError {
  const minSpan = 0.1;
  if (Math.abs(left - center) < minSpan || Math.abs(right - center) < minSpan) return 'same_values';
  if (Math.sign(left - center) === Math.sign(right - center)) return 'left_right_same_side';
  return { axis, center, left, right, deadzone };
}

/** Normalised steering in [−1, 1] (positive = left) from a raw axis value. */
export function applyAxisCalibration(c: AxisCalibration, raw: number): number {
  const toLeft = Math.sign(c.left - c.center) === Math.sign(raw - c.center);
  const end = toLeft ? c.left : c.right;
  const span = end - c.center;
  const u = span === 0 ? 0 : clamp((raw - c.center) / span, 0, 1);
  const live = u <= c.deadzone ? 0 : (u - c.deadzone) / (1 - c.deadzone);
  return toLeft ? live : -live;
}

export function applyPedalCalibration(c: PedalCalibration, raw: number): number {
  const span = c.pressed - c.released;
  return span === 0 ? 0 : clamp((raw - c.released) / span, 0, 1);
}

/**
 * The axis that moved most between two snapshots of `Gamepad.axes`, used to
 * find which axis is the wheel (or a pedal) while the user moves it.
 */
export function mostMovedAxis(before: readonly number[], after: readonly number[]): { axis: number; delta: number } | null {
  let best: { axis: number; delta: number } | null = null;
  const n = Math.min(before.length, after.length);
  for (let i = 0; i < n; i++) {
    const delta = Math.abs((after[i] ?? 0) - (before[i] ?? 0));
    if (delta > 0.2 && (!best || delta > best.delta)) best = { axis: i, delta };
  }
  return best;
}

/** The conventional mapping of a standard gamepad with no calibration: left stick x, inverted (stick right = steer right). */
export const DEFAULT_STEER: AxisCalibration = { axis: 0, center: 0, left: -1, right: 1, deadzone: 0.05 };
