//! Replay of a finished session: the pose at any session time, from the
//! recorded ticks (interpolated between two ticks of one attempt, never
//! across a reset), the cones hit by then in that attempt, and a playback
//! clock at 1×, 2× or 4×. Pure: the review page drives it.

import type { TickRecord } from '../api/types';
import { lerpPose, type Pose } from './interp';
import type { TimedEvent } from './trace';

/** Playback rates offered. */
export const REPLAY_RATES = [1, 2, 4] as const;

/** The index of the last tick at or before `t_s` (0 before the first); `times` ascending. */
export function tickIndexAt(times: readonly number[], t_s: number): number {
  let lo = 0;
  let hi = times.length - 1;
  if (hi < 0 || t_s <= times[0]!) return 0;
  if (t_s >= times[hi]!) return hi;
  while (hi - lo > 1) {
    const mid = (lo + hi) >> 1;
    if (times[mid]! <= t_s) lo = mid;
    else hi = mid;
  }
  return lo;
}

export function poseOfTick(t: TickRecord): Pose {
  return {
    x_m: t.car.x_m,
    y_m: t.car.y_m,
    heading_rad: t.car.heading_rad,
    wheel_angle_rad: t.wheel.angle_rad,
    hand_angle_rad: t.input.hand_angle_rad ?? null,
    expert_angle_rad: t.expert_angle_rad ?? null,
    guidance_torque_nm: t.wheel.guidance_torque_nm,
    speed_mps: t.car.speed_mps,
  };
}

/** The car at session time `t_s`; null without ticks. */
export function poseAt(ticks: readonly TickRecord[], times: readonly number[], t_s: number): Pose | null {
  const i = tickIndexAt(times, t_s);
  const a = ticks[i];
  if (!a) return null;
  const b = ticks[i + 1];
  const ta = times[i]!;
  const tb = times[i + 1];
  // Between two ticks of one attempt (a reset starts the next at the start line).
  if (!b || tb == null || b.time_s < a.time_s || t_s <= ta) return poseOfTick(a);
  return lerpPose(poseOfTick(a), poseOfTick(b), Math.min(1, (t_s - ta) / (tb - ta)));
}

/** The cones hit by `t_s` in the attempt under way then (`attemptStart_s` is when it began). */
export function hitsBy(events: readonly TimedEvent[], attemptStart_s: number, t_s: number): Set<number> {
  const out = new Set<number>();
  for (const e of events) {
    if (e.event.kind !== 'cone_hit' || e.t_s == null) continue;
    if (e.t_s >= attemptStart_s && e.t_s <= t_s) out.add(e.event.cone);
  }
  return out;
}

/** A playback clock over [start_s, end_s]: plays at `rate`× the wall clock, stops at the end. */
export class ReplayClock {
  t_s: number;
  playing = false;
  rate = 1;

  constructor(
    readonly start_s: number,
    readonly end_s: number,
  ) {
    this.t_s = start_s;
  }

  /** Moves to `t_s` (clamped). */
  seek(t_s: number): void {
    this.t_s = Math.min(this.end_s, Math.max(this.start_s, t_s));
  }

  /** Play from where it is (from the start again if it is at the end). */
  play(): void {
    if (this.t_s >= this.end_s) this.t_s = this.start_s;
    this.playing = true;
  }

  pause(): void {
    this.playing = false;
  }

  /** Advances by `wall_s` of wall time; returns true if the time moved. */
  advance(wall_s: number): boolean {
    if (!this.playing || !(wall_s > 0)) return false;
    this.seek(this.t_s + wall_s * this.rate);
    if (this.t_s >= this.end_s) this.playing = false;
    return true;
  }
}
