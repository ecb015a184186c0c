//! Browser haptics: gamepad rumble that grows with |guidance torque|.
//! Dual-rumble has no direction, so the strong motor carries the size and
//! the weak one adds a buzz when the torque is near its limit; the direction
//! is shown visually (torque arrow, wheel pull).

import { clamp } from './units';

export interface RumbleEffect {
  duration: number;
  startDelay: number;
  strongMagnitude: number;
  weakMagnitude: number;
}

/** Below this fraction of the torque limit the pad stays still (no buzz at rest). */
export const RUMBLE_THRESHOLD = 0.03;

/**
 * Rumble parameters for one frame of guidance torque. `duration_ms` slightly
 * longer than the refresh period keeps the motor running without gaps.
 */
export function rumbleFor(torque_nm: number, torque_max_nm: number, duration_ms = 100): RumbleEffect | null {
  if (!(torque_max_nm > 0) || !Number.isFinite(torque_nm)) return null;
  const u = clamp(Math.abs(torque_nm) / torque_max_nm, 0, 1);
  if (u < RUMBLE_THRESHOLD) return null;
  return {
    duration: duration_ms,
    startDelay: 0,
    strongMagnitude: u,
    weakMagnitude: u > 0.8 ? clamp((u - 0.8) / 0.2, 0, 1) : 0,
  };
}
