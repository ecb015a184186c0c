//! Axis ranges chosen from what a chart shows, not from uPlot's defaults
//! (which give an all-zero series a 0–100 axis).

/** Headroom over the largest value, so a line at the limit stays inside the frame. */
const HEADROOM = 1.05;

/**
 * The guidance torque axis, N·m: symmetric, ± the session's torque limit
 * (`settings.guidance.envelope.torque_max_nm`), widened if a recorded
 * torque goes past it. With guidance off (all zeros) it is still ±τ_max.
 */
export function torqueAxisRange(values: readonly number[], torque_max_nm: number): [number, number] {
  let m = Number.isFinite(torque_max_nm) && torque_max_nm > 0 ? torque_max_nm : 0;
  for (const v of values) if (Number.isFinite(v)) m = Math.max(m, Math.abs(v));
  if (m === 0) m = 1;
  return [-m * HEADROOM, m * HEADROOM];
}
