//! The guidance law beside a physical wheel: a faithful port of the server's
//! `RemoteLaw` (`server/src/guidance/remote.rs`, with `Reference::step` from
//! `guidance/reference.rs` and `slew_toward` from `guidance/envelope.rs`),
//! stepped at the wheel's input-report rate from the parameters the server
//! streams once per tick (the `guidance` field of a `state` frame).
//!
//! Same arithmetic in the same order as the Rust, so the torques agree to
//! rounding; `web/test/guidance-law.test.ts` replays the server's golden
//! vectors (`web/test/fixtures/guidance-golden.json`) and holds the two to
//! 1e-9 N·m. This is the only copy of server logic allowed in the browser:
//! change it only together with the Rust and regenerated vectors.
//!
//! It owns the law and its own safety (stale stream, stop, non-finite input:
//! ramp to zero at the slew rate; output finite, within ±τ_max, slew-limited).
//! It must not know about devices, sockets or clocks: the caller passes `dt`.

import type { GuidanceStream } from '../api/types';

/** What the server streams per tick (generated from the Rust `GuidanceStream`). */
export type { GuidanceStream };

/** The control tick, s (the server's `TICK_DT_S` = 1/30): the ramp of a new target lasts one tick. */
export const TICK_DT_S = 1.0 / 30;
/** The reference starts from the wheel's rate clamped to this, rad/s (the server's `START_RATE_CLAMP_RADPS`). */
export const START_RATE_CLAMP_RADPS = 50.0;
/** Within this relative rounding of one slew step the output lands on the goal exactly (the server's `SNAP_TOLERANCE`). */
export const SNAP_TOLERANCE = 1e-9;
/** The slew limit before any usable stream, N·m/s (the server's `FALLBACK_SLEW_NM_PER_S`). */
export const FALLBACK_SLEW_NM_PER_S = 60.0;

/** Rust's `f64::clamp` (min ≤ max is guaranteed by the callers). */
const clamp = (v: number, min: number, max: number): number => (v < min ? min : v > max ? max : v);

/** The critically damped reference θr (the server's `Reference`). */
interface Reference {
  angle_rad: number;
  rate_radps: number;
}

/** One exact zero-order-hold step of the reference towards `target_rad` (the server's `Reference::step`). */
export function referenceStep(r: Reference, target_rad: number, omega_radps: number, dt_s: number): void {
  const x = r.angle_rad - target_rad;
  const v = r.rate_radps;
  const decay = Math.exp(-omega_radps * dt_s);
  const c = v + omega_radps * x;
  const x_next = decay * (x + c * dt_s);
  const v_next = decay * (v - omega_radps * c * dt_s);
  r.angle_rad = target_rad + x_next;
  r.rate_radps = v_next;
}

/** One slew-limited move from `last` towards `goal` by at most `step` (the server's `slew_toward`). */
export function slewToward(last: number, goal: number, step: number): number {
  const change = goal - last;
  if (Math.abs(change) <= step * (1.0 + SNAP_TOLERANCE)) return last + change;
  return last + clamp(change, -step, step);
}

function streamFinite(s: GuidanceStream): boolean {
  return (
    [s.target_rad, s.authority, s.stiffness_nm_per_rad, s.damping_nms_per_rad, s.feedforward, s.align_torque_nm, s.torque_max_nm, s.slew_nm_per_s, s.bandwidth_radps, s.stale_after_s].every(
      (v) => Number.isFinite(v),
    ) &&
    s.torque_max_nm >= 0.0 &&
    s.slew_nm_per_s > 0.0
  );
}

/** The law beside the wheel: one per session, stepped at the device's rate. */
export class RemoteLaw {
  private stream: GuidanceStream | null = null;
  /** Where the ramp of the current target started, rad (null until the reference exists: engaging ramps from the wheel). */
  private rampFrom: number | null = null;
  private sinceStream_s = 0;
  private reference: Reference | null = null;
  private last_nm = 0;
  /** The slew limit of the last usable stream, N·m/s. */
  private slew_nm_per_s = FALLBACK_SLEW_NM_PER_S;
  private stopped = false;

  /** The torque last put out, N·m. */
  lastNm(): number {
    return this.last_nm;
  }

  /** The stream in force (null when none or the last one was not finite). */
  current(): GuidanceStream | null {
    return this.stream;
  }

  /** The ramp's input into the current target. */
  private rampInput(stream: GuidanceStream, from: number): number {
    const fraction = Math.min(this.sinceStream_s / TICK_DT_S, 1.0);
    return from + (stream.target_rad - from) * fraction;
  }

  /** A new stream from the server. An older tick than the one in force is ignored; a stream with a non-finite value counts as none. */
  receive(stream: GuidanceStream): void {
    if (this.stream !== null && stream.tick < this.stream.tick) return;
    const from = this.stream !== null && this.reference !== null && this.rampFrom !== null ? this.rampInput(this.stream, this.rampFrom) : null;
    if (streamFinite(stream)) {
      this.slew_nm_per_s = stream.slew_nm_per_s;
      this.stream = { ...stream };
      this.rampFrom = from;
    } else {
      this.stream = null;
      this.rampFrom = null;
    }
    this.sinceStream_s = 0.0;
  }

  /** Stop: the torque ramps to zero and stays there until `resume`. */
  stop(): void {
    this.stopped = true;
  }

  /** Undo `stop`; guidance re-engages from the wheel's state with the next stream. */
  resume(): void {
    this.stopped = false;
    this.stream = null;
    this.rampFrom = null;
    this.reference = null;
  }

  /** One step of `dt_s` seconds with the wheel at `angle_rad`, turning at `rate_radps`: the torque to apply, N·m (positive = left). */
  step(angle_rad: number, rate_radps: number, dt_s: number): number {
    const dt = Number.isFinite(dt_s) && dt_s > 0.0 ? dt_s : 0.0;
    this.sinceStream_s += dt;
    const goal = this.goal(angle_rad, rate_radps, dt);
    let max: number;
    let slew: number;
    if (this.stream !== null && goal !== null) {
      max = this.stream.torque_max_nm;
      slew = this.stream.slew_nm_per_s;
    } else if (this.stream !== null) {
      max = Math.max(this.stream.torque_max_nm, Math.abs(this.last_nm));
      slew = this.stream.slew_nm_per_s;
    } else {
      max = Math.abs(this.last_nm);
      slew = this.slew_nm_per_s;
    }
    if (goal === null) {
      this.reference = null;
      this.rampFrom = null;
    }
    const g = goal === null ? 0.0 : clamp(goal, -max, max);
    const next = slewToward(this.last_nm, g, slew * dt);
    this.last_nm = clamp(next, -max, max);
    return this.last_nm;
  }

  /** The torque the law asks for, before the slew limit; null = ramp out. */
  private goal(angle_rad: number, rate_radps: number, dt: number): number | null {
    const stream = this.stream;
    if (stream === null) return null;
    if (this.stopped || !(Number.isFinite(angle_rad) && Number.isFinite(rate_radps)) || dt === 0.0 || this.sinceStream_s > stream.stale_after_s) return null;
    if (this.reference === null) {
      this.reference = { angle_rad, rate_radps: clamp(rate_radps, -START_RATE_CLAMP_RADPS, START_RATE_CLAMP_RADPS) };
    }
    const r = { ...this.reference };
    if (this.rampFrom === null) this.rampFrom = r.angle_rad;
    const input_rad = this.rampInput(stream, this.rampFrom);
    // The PD sum of the server's `pd_torque`: P on the angle error, D on the rate error, f on the aligning torque.
    const torque = stream.stiffness_nm_per_rad * (r.angle_rad - angle_rad) + stream.damping_nms_per_rad * (r.rate_radps - rate_radps) + stream.feedforward * stream.align_torque_nm;
    referenceStep(this.reference, input_rad, stream.bandwidth_radps, dt);
    return Number.isFinite(torque) ? torque : null;
  }
}
