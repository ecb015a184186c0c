//! The force loop in the browser: on every input report of the wheel (250–
//! 1000 Hz) the rim's rate from a filtered difference of angles, one step of
//! the guidance law (`lib/guidance-law.ts`) on the server's latest stream,
//! then the safety layer applied last (`safety.ts`: clamp to the stream's
//! τ_max and the device's peak, slew limit, finite), and the force τ/peak
//! sent with at most one report in flight (always the newest value).
//!
//! Stops — any of them zeroes the force at once (a zero report sent within
//! one report's time) and holds it at zero until every stop is lifted:
//! - `socket`: the session's WebSocket closed or is reconnecting (lifted when it is open again);
//! - `hidden`: the tab is hidden (`visibilitychange`; lifted when visible);
//! - `button` / `key`: the stop button or `STOP_KEY` (lifted by the resume button);
//! - `page`: `pagehide` / `beforeunload` (the zero report is sent directly, not queued).
//! A stream that stops arriving (a stalled server) or a non-finite value
//! ramps the law itself to zero (stale after `stale_after_s`, then τ_max/slew);
//! the safety layer starts the same ramp from the device's own torque as
//! soon as the stream is stale (sooner when the device's peak is below τ_max).
//! Between reports (a wheel that reports only on change) the loop steps on
//! a timer with the last angle.
//!
//! It owns the loop and the page-level stop events; it must not build
//! reports (the device does) or talk to the server (the drive page sends
//! the angle and hands over each `state` frame's `guidance`).

import { RemoteLaw, type GuidanceStream } from '../lib/guidance-law';
import { RateFilter } from './axis';
import type { WheelDevice } from './device';
import { LatestSender, SafetyLimiter } from './safety';

/** The key that stops the force (`KeyboardEvent.key`); docs/wheels.md. */
export const STOP_KEY = 'Escape';
/**
 * Without an input report for this long the loop steps on its timer with
 * the last angle, ms: a wheel that reports only when it moves is still
 * stepped at 50 Hz while it is still. Longer than the gaps a busy page puts
 * between bursts of reports, whose (earlier) event times would otherwise
 * fall behind the timer's step and be skipped.
 */
export const REPORT_GAP_MS = 20;
/** The timer's period, ms (the browser may stretch it; reports drive the loop when they flow). */
export const TIMER_PERIOD_MS = 5;

export type StopReason = 'socket' | 'hidden' | 'button' | 'key' | 'page';

export interface ForceStatus {
  /** The force fraction last sent, [−1, 1], positive = left. */
  force: number;
  /** Its torque, N·m (after the safety layer). */
  torque_nm: number;
  /** The law's torque, N·m (before the safety layer). */
  law_nm: number;
  /** The stops in force (empty: forces flow). */
  stops: StopReason[];
  /** Whether a usable stream is in force. */
  engaged: boolean;
  /** Steps taken, and reports sent / replaced before sending. */
  steps: number;
  sent: number;
  dropped: number;
}

const sameBytes = (a: Uint8Array, b: Uint8Array) => a.length === b.length && a.every((v, i) => v === b[i]);

export class ForceLoop {
  private readonly law = new RemoteLaw();
  private readonly limiter: SafetyLimiter;
  private readonly rate = new RateFilter();
  private readonly sender: LatestSender<number>;
  private readonly stops = new Set<StopReason>();
  private lastStep_ms = -Infinity;
  /** When the last input report was handled (page clock), ms. */
  private lastReport_ms = -Infinity;
  private law_nm = 0;
  /** Time stepped since the last stream, s (the law's own clock of staleness). */
  private sinceStream_s = 0;
  private steps = 0;
  private timer: ReturnType<typeof setInterval> | null = null;
  private readonly unhook: Array<() => void> = [];
  /** Called when the stops change (for the page's buttons). */
  onStops: ((stops: StopReason[]) => void) | null = null;

  constructor(
    private readonly wheel: WheelDevice,
    onError: (e: unknown) => void = () => undefined,
  ) {
    this.limiter = new SafetyLimiter(wheel.info.peak_nm);
    this.sender = new LatestSender<number>(
      (f) => wheel.sendForce(f),
      (a, b) => sameBytes(wheel.forceReport(a).data, wheel.forceReport(b).data),
      onError,
    );
  }

  /** Starts stepping on the wheel's reports and listening for the page's stop events. */
  start(): void {
    this.wheel.onAngle = (angle, t) => {
      this.lastReport_ms = performance.now();
      this.step(angle, t);
    };
    this.timer = setInterval(() => {
      const now = performance.now();
      if (now - this.lastReport_ms > REPORT_GAP_MS && now - this.lastStep_ms > REPORT_GAP_MS && Number.isFinite(this.wheel.angle_rad)) this.step(this.wheel.angle_rad, now);
    }, TIMER_PERIOD_MS);
    const on = <K extends keyof WindowEventMap>(target: Window, type: K, fn: (e: WindowEventMap[K]) => void) => {
      target.addEventListener(type, fn);
      this.unhook.push(() => target.removeEventListener(type, fn));
    };
    const onVisibility = () => (document.visibilityState === 'hidden' ? this.stop('hidden') : this.resume('hidden'));
    document.addEventListener('visibilitychange', onVisibility);
    this.unhook.push(() => document.removeEventListener('visibilitychange', onVisibility));
    if (document.visibilityState === 'hidden') this.stop('hidden');
    on(window, 'pagehide', () => this.stop('page'));
    on(window, 'beforeunload', () => this.stop('page'));
    on(window, 'keydown', (e) => {
      if (e.key === STOP_KEY) this.stop('key');
    });
  }

  /** A `state` frame's `guidance` (absent or null when guidance is not engaged: the law then ramps out on its own). */
  receive(g: GuidanceStream | null | undefined): void {
    if (!g) return;
    this.law.receive(g);
    // An older tick is ignored by the law, and does not refresh the stream either.
    if (this.law.current()?.tick === g.tick) this.sinceStream_s = 0;
  }

  /** Zero the force now and hold it there until `resume(reason)`. */
  stop(reason: StopReason): void {
    this.stops.add(reason);
    this.law.stop();
    this.limiter.zero();
    if (reason === 'page' || reason === 'hidden') {
      // The page may be frozen next: the zero goes out directly, not behind a report in flight.
      this.wheel.stopNow();
    }
    this.sender.force(0);
    this.onStops?.(this.status().stops);
  }

  /** Lifts one stop; forces flow again (re-engaging from the wheel's state) when none is left. */
  resume(reason: StopReason): void {
    if (!this.stops.delete(reason)) return;
    if (this.stops.size === 0) this.law.resume();
    this.onStops?.(this.status().stops);
  }

  /** Lifts the user's stops (the resume button). */
  resumeUser(): void {
    this.resume('button');
    this.resume('key');
  }

  status(): ForceStatus {
    return {
      force: this.limiter.lastForce(),
      torque_nm: this.limiter.lastNm(),
      law_nm: this.law_nm,
      stops: [...this.stops],
      engaged: this.law.current() !== null,
      steps: this.steps,
      sent: this.sender.sent,
      dropped: this.sender.dropped,
    };
  }

  /** Stops everything, sends zero and lets go of the events (the wheel stays connected). */
  dispose(): void {
    if (this.timer) clearInterval(this.timer);
    this.timer = null;
    for (const u of this.unhook.splice(0)) u();
    if (this.wheel.onAngle) this.wheel.onAngle = null;
    this.law.stop();
    this.limiter.zero();
    this.wheel.stopNow();
  }

  private step(angle_rad: number, t_ms: number): void {
    const t = Math.max(t_ms, this.lastStep_ms);
    const { rate_radps, dt_s } = this.rate.sample(angle_rad, t / 1000);
    // A zero step would make the law drop its reference: wait for time to pass.
    if (!(dt_s > 0)) return;
    this.lastStep_ms = t;
    this.steps++;
    this.law_nm = this.law.step(angle_rad, rate_radps, dt_s);
    this.sinceStream_s += dt_s;
    if (this.stops.size > 0) {
      this.sender.offer(0);
      return;
    }
    const s = this.law.current();
    const release = s !== null && this.sinceStream_s > s.stale_after_s;
    const torque = this.limiter.apply({ torque_nm: this.law_nm, stream_max_nm: s?.torque_max_nm ?? null, slew_nm_per_s: s?.slew_nm_per_s ?? null, dt_s, release });
    this.sender.offer(this.limiter.forceOf(torque));
  }
}
