//! A session's ticks as columns for plotting (seconds, degrees, km/h at
//! this edge), plus its events with their times.
//!
//! Events recorded between ticks (control commands, the watchdog) carry no
//! time in the trace: each is placed at the tick it belongs to from its
//! place in the event topic, between the ticks of the tick events around it.
//! An attempt's first `start` is at its first tick, a `reset` at the next
//! attempt's first tick, `finish` at the last tick; any other is placed at
//! the earliest tick it can belong to, with the latest one kept beside it
//! (`until_s`) when the order leaves a choice.

import type { Event as RunEvent, TickRecord } from '../api/types';
import { angleDiff } from './interp';
import { degFromRad, fmt, kmhFromMps } from './units';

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
  /** Heading, ° from +x counter-clockwise, unwrapped (continuous through ±180° within an attempt). */
  heading_deg: number[];
}

export interface TimedEvent {
  /** Session time of the tick the event belongs to (the earliest it can be, for one between ticks); null only without ticks. */
  t_s: number | null;
  /** For an event between ticks whose tick the order does not fix: the latest tick it can belong to. */
  until_s?: number;
  event: RunEvent;
}

/** The time of an event in words: `12.30`, or `12.30–15.00` when only the ticks around it are known. */
export function eventTimeText(e: TimedEvent, digits = 2): string {
  if (e.t_s == null) return '–';
  return e.until_s != null && e.until_s > e.t_s ? `${e.t_s.toFixed(digits)}–${e.until_s.toFixed(digits)}` : e.t_s.toFixed(digits);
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
  const c: TraceColumns = { t_s: sessionTimes(ticks), x_m: [], y_m: [], wheel_deg: [], hand_deg: [], expert_deg: [], speed_kmh: [], speed_cmd_kmh: [], torque_nm: [], authority: [], lat_accel_mps2: [], heading_deg: [] };
  let prev: TickRecord | null = null;
  let heading = 0;
  for (const t of ticks) {
    // Unwrapped within an attempt: add the short way round from the last tick.
    if (prev == null || t.time_s < prev.time_s) heading = degFromRad(t.car.heading_rad);
    else heading += degFromRad(angleDiff(prev.car.heading_rad, t.car.heading_rad));
    c.heading_deg.push(heading);
    prev = t;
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
 * Every event of a recording in order, each at the session time of its
 * tick (see `sessionTimes`): those of the ticks at their tick; those only
 * in the event topic (recorded between ticks) where their order puts them
 * (see the module's opening). `all` is the event topic (a superset of the
 * ticks' events, same order).
 */
export function timedEvents(ticks: readonly TickRecord[], all: readonly RunEvent[] = []): TimedEvent[] {
  const times = sessionTimes(ticks);
  const inTicks: Array<{ tick: number; event: RunEvent }> = [];
  ticks.forEach((t, i) => {
    for (const event of t.events) inTicks.push({ tick: i, event });
  });
  const at = (i: number): TimedEvent['t_s'] => times[i] ?? null;
  if (all.length <= inTicks.length) return inTicks.map(({ tick, event }) => ({ t_s: at(tick), event }));
  const runs = attempts(ticks);
  const out: TimedEvent[] = [];
  let run = 0; // the attempt the next event belongs to
  let lastTick: number | null = null; // the tick of the last tick event placed in this attempt
  let started = false; // this attempt's first start seen
  let j = 0;
  for (const event of all) {
    const next = inTicks[j];
    if (next && JSON.stringify(next.event) === JSON.stringify(event)) {
      while (run < runs.length - 1 && next.tick >= runs[run]![1]) [run, lastTick, started] = [run + 1, null, false];
      out.push({ t_s: at(next.tick), event });
      lastTick = next.tick;
      j++;
      continue;
    }
    const [first, end] = runs[run] ?? [0, 0];
    if (ticks.length === 0) {
      out.push({ t_s: null, event });
    } else if (event.kind === 'control' && event.command === 'reset' && run < runs.length - 1) {
      // The next attempt's first tick, and the events after it belong to that attempt.
      run++;
      [lastTick, started] = [null, false];
      out.push({ t_s: at(runs[run]![0]), event });
    } else if (event.kind === 'control' && event.command === 'start' && !started && lastTick == null) {
      started = true;
      out.push({ t_s: at(first), event });
    } else if (event.kind === 'control' && event.command === 'finish') {
      out.push({ t_s: at(Math.max(first, end - 1)), event });
    } else {
      if (event.kind === 'control' && event.command === 'start') started = true;
      const lo = lastTick ?? first;
      const nextTick = next && next.tick < end ? next.tick : end - 1;
      const hi = Math.max(lo, nextTick);
      const e: TimedEvent = { t_s: at(lo), event };
      if (hi > lo) e.until_s = times[hi]!;
      out.push(e);
    }
  }
  // Anything left (a tick event missing from the topic) still counts.
  return out.concat(inTicks.slice(j).map(({ tick, event }) => ({ t_s: at(tick), event })));
}

/** Headings, rad, as degrees without the jumps at ±180° (each step taken the short way round). */
export function unwrappedDeg(rad: readonly number[]): number[] {
  const out: number[] = [];
  let prev: number | null = null;
  let acc = 0;
  for (const r of rad) {
    acc = prev == null ? r : acc + angleDiff(prev, r);
    prev = r;
    out.push(degFromRad(acc));
  }
  return out;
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
    case 'outside_trained_speed':
      return `${fmt(kmhFromMps(e.speed_mps), 0)} km/h: outside the expert's ${fmt(kmhFromMps(e.range.min_mps), 0)}–${fmt(kmhFromMps(e.range.max_mps), 0)} km/h`;
    case 'inside_trained_speed':
      return `${fmt(kmhFromMps(e.speed_mps), 0)} km/h: back in the expert's speeds`;
    default:
      return (e as { kind: string }).kind;
  }
}
