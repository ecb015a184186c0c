//! A session's ticks as columns for plotting (seconds, degrees, km/h at
//! this edge), plus its events with their times.

import type { Event as RunEvent, TickRecord } from '../api/types';
import { degFromRad, kmhFromMps } from './units';

export interface TraceColumns {
  t_s: number[];
  x_m: number[];
  y_m: number[];
  wheel_deg: number[];
  hand_deg: Array<number | null>;
  expert_deg: Array<number | null>;
  speed_kmh: number[];
  speed_cmd_kmh: Array<number | null>;
  torque_nm: number[];
  authority: number[];
  lat_accel_mps2: number[];
}

export interface TimedEvent {
  /** Time of the tick the event belongs to; null for one recorded between ticks (a control command while paused, say). */
  t_s: number | null;
  event: RunEvent;
}

/** Control tick period, s (30 Hz). */
const TICK_S = 1 / 30;

/**
 * Session time of each tick, s: the run's `time_s` restarts at 0 after a
 * reset, so each restart continues one tick after the last time before it,
 * keeping the time axis increasing across attempts.
 */
export function sessionTimes(ticks: readonly TickRecord[]): number[] {
  const out: number[] = [];
  let offset = 0;
  let prev = -Infinity;
  for (const t of ticks) {
    if (t.time_s + offset < prev) offset = prev + TICK_S - t.time_s;
    prev = t.time_s + offset;
    out.push(prev);
  }
  return out;
}

/** Index ranges [start, end) of the attempts (a reset starts a new one). */
export function attempts(ticks: readonly TickRecord[]): Array<[number, number]> {
  const out: Array<[number, number]> = [];
  let start = 0;
  for (let i = 1; i < ticks.length; i++) {
    if (ticks[i]!.time_s < ticks[i - 1]!.time_s) {
      out.push([start, i]);
      start = i;
    }
  }
  if (ticks.length > 0) out.push([start, ticks.length]);
  return out;
}

export function columns(ticks: readonly TickRecord[]): TraceColumns {
  const c: TraceColumns = { t_s: sessionTimes(ticks), x_m: [], y_m: [], wheel_deg: [], hand_deg: [], expert_deg: [], speed_kmh: [], speed_cmd_kmh: [], torque_nm: [], authority: [], lat_accel_mps2: [] };
  for (const t of ticks) {
    c.x_m.push(t.car.x_m);
    c.y_m.push(t.car.y_m);
    c.wheel_deg.push(degFromRad(t.wheel.angle_rad));
    c.hand_deg.push(t.input.hand_angle_rad == null ? null : degFromRad(t.input.hand_angle_rad));
    c.expert_deg.push(t.expert_angle_rad == null ? null : degFromRad(t.expert_angle_rad));
    c.speed_kmh.push(kmhFromMps(t.car.speed_mps));
    c.speed_cmd_kmh.push(t.input.speed_command_mps == null ? null : kmhFromMps(t.input.speed_command_mps));
    c.torque_nm.push(t.wheel.guidance_torque_nm);
    c.authority.push(t.authority);
    c.lat_accel_mps2.push(t.car.lateral_accel_mps2);
  }
  return c;
}

/**
 * Every event of a recording in order: those of the ticks with their tick's
 * session time (see `sessionTimes`), and those only in the event topic (recorded between ticks) without
 * one. `all` is the event topic (a superset of the ticks' events, same order).
 */
export function timedEvents(ticks: readonly TickRecord[], all: readonly RunEvent[] = []): TimedEvent[] {
  const times = sessionTimes(ticks);
  const inTicks: TimedEvent[] = [];
  ticks.forEach((t, i) => {
    for (const event of t.events) inTicks.push({ t_s: times[i]!, event });
  });
  if (all.length <= inTicks.length) return inTicks;
  // A reset is known to sit just before the first tick of the next attempt.
  const resetTimes = attempts(ticks).slice(1).map(([start]) => times[start]!);
  const out: TimedEvent[] = [];
  let j = 0;
  for (const event of all) {
    const next = inTicks[j];
    if (next && JSON.stringify(next.event) === JSON.stringify(event)) {
      out.push(next);
      j++;
    } else if (event.kind === 'control' && event.command === 'reset' && resetTimes.length > 0) {
      out.push({ t_s: resetTimes.shift()!, event });
    } else out.push({ t_s: null, event });
  }
  // Anything left (a tick event missing from the topic) still counts.
  return out.concat(inTicks.slice(j));
}

/**
 * The path as a function of x for an x-axis plot: keeps the ticks where x
 * does not go back (the car only drives forward along the course; a stop
 * repeats x and is dropped), so the points stay in path order.
 */
export function forwardPath(x: readonly number[], y: readonly number[]): [number[], number[]] {
  const xs: number[] = [];
  const ys: number[] = [];
  let last = -Infinity;
  for (let i = 0; i < x.length; i++) {
    const xi = x[i]!;
    if (xi > last) {
      xs.push(xi);
      ys.push(y[i]!);
      last = xi;
    }
  }
  return [xs, ys];
}

export function eventLabel(e: RunEvent): string {
  switch (e.kind) {
    case 'cone_hit':
      // Numbered from 1, as the server's fail reasons name cones.
      return `cone ${e.cone + 1} hit${e.set != null ? ` (set ${e.set + 1})` : ''}`;
    case 'set_entered':
      return `entered set ${e.set + 1}`;
    case 'off_road':
      return 'off road';
    case 'finished':
      return 'finish line';
    case 'watchdog':
      return `watchdog: ${e.state}`;
    case 'control':
      return e.command;
    default:
      return (e as { kind: string }).kind;
  }
}
