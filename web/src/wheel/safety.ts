//! The last word on the torque sent to a physical wheel, and how it is sent.
//!
//! `SafetyLimiter` is applied after the guidance law, whatever the law did:
//! a non-finite torque ramps to zero, so does a stale stream (from the
//! device's torque, which may be below the law's when the device's peak is
//! the smaller limit), the torque is clamped to the smaller
//! of the stream's τ_max and the device's peak, and every change is slew
//! limited at the stream's rate; its output is always finite. The force
//! sent is that torque over the device's peak, in [−1, 1].
//!
//! `LatestSender` keeps at most one output report in flight and always
//! sends the newest force: a value that arrives while a report is on the
//! wire replaces any older one waiting, so a slow device never gets a queue
//! of stale forces.
//!
//! Pure except `LatestSender`, which only calls the send function it is given.

import { FALLBACK_SLEW_NM_PER_S, slewToward } from '../lib/guidance-law';

/** The default peak torque of a PID wheel, N·m (a setting: the PID class does not report it). */
export const DEFAULT_PID_PEAK_NM = 2;
/** The longest step the limiter's slew budget grows over, s (after a gap the torque still moves at most this much worth). */
export const MAX_STEP_S = 0.02;

export interface LimitInput {
  /** The law's torque, N·m (any value). */
  torque_nm: number;
  /** The stream's τ_max, N·m (null with no stream: the device's peak bounds it). */
  stream_max_nm: number | null;
  /** The stream's slew limit, N·m/s (null: the fallback). */
  slew_nm_per_s: number | null;
  dt_s: number;
  /** The law is ramping out (its stream is stale): ramp the device's torque to zero from where it is. */
  release?: boolean;
}

export class SafetyLimiter {
  private last_nm = 0;

  constructor(
    /** The device's peak torque, N·m: nothing above it is ever asked for. */
    readonly peak_nm: number,
  ) {}

  /** The torque last let through, N·m. */
  lastNm(): number {
    return this.last_nm;
  }

  /** The force fraction of the last torque, in [−1, 1]. */
  lastForce(): number {
    return this.forceOf(this.last_nm);
  }

  forceOf(torque_nm: number): number {
    if (!(this.peak_nm > 0)) return 0;
    return Math.min(1, Math.max(-1, torque_nm / this.peak_nm));
  }

  /** One step: the torque to send, N·m. */
  apply(x: LimitInput): number {
    const dt = Number.isFinite(x.dt_s) && x.dt_s > 0 ? Math.min(x.dt_s, MAX_STEP_S) : 0;
    const peak = this.peak_nm > 0 ? this.peak_nm : 0;
    const streamMax = x.stream_max_nm != null && Number.isFinite(x.stream_max_nm) && x.stream_max_nm >= 0 ? x.stream_max_nm : peak;
    const max = Math.min(peak, streamMax);
    const slew = x.slew_nm_per_s != null && Number.isFinite(x.slew_nm_per_s) && x.slew_nm_per_s > 0 ? x.slew_nm_per_s : FALLBACK_SLEW_NM_PER_S;
    const goal = !x.release && Number.isFinite(x.torque_nm) ? Math.min(max, Math.max(-max, x.torque_nm)) : 0;
    const next = slewToward(this.last_nm, goal, slew * dt);
    // The previous value may exceed a new, smaller limit: the slew brings it in, the clamp to the peak never lets it out.
    this.last_nm = Number.isFinite(next) ? Math.min(peak, Math.max(-peak, next)) : 0;
    return this.last_nm;
  }

  /** Forget the ramp: the next output starts from zero (after a hard stop has been sent). */
  zero(): void {
    this.last_nm = 0;
  }
}

/** Sends the newest value, one at a time. */
export class LatestSender<T> {
  private inFlight = false;
  private pending: { value: T } | null = null;
  private last: T | undefined;
  /** Reports sent, and values replaced before they could be sent. */
  sent = 0;
  dropped = 0;

  constructor(
    private readonly send: (value: T) => Promise<void>,
    /** Whether two values would make the same report (then the second is not sent). */
    private readonly same: (a: T, b: T) => boolean,
    private readonly onError: (e: unknown) => void,
  ) {}

  /** Asks for `value` to be sent: now if the line is free, else after the report in flight (replacing any waiting value). */
  offer(value: T): void {
    if (this.inFlight) {
      if (this.pending) this.dropped++;
      this.pending = { value };
      return;
    }
    if (this.last !== undefined && this.same(this.last, value)) return;
    this.start(value);
  }

  /** Sends `value` even if it equals the last one (a stop must always reach the device). */
  force(value: T): void {
    this.last = undefined;
    this.offer(value);
  }

  get busy(): boolean {
    return this.inFlight;
  }

  private start(value: T): void {
    this.inFlight = true;
    this.last = value;
    this.sent++;
    this.send(value).then(
      () => this.done(),
      (e: unknown) => {
        this.last = undefined;
        this.onError(e);
        this.done();
      },
    );
  }

  private done(): void {
    this.inFlight = false;
    const p = this.pending;
    this.pending = null;
    if (p) this.offer(p.value);
  }
}
