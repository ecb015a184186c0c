import { describe, expect, it } from 'vitest';
import { backoffDelay } from '../src/lib/backoff';
import { rumbleFor } from '../src/lib/haptics';
import { degFromRad, formatLapTime, kmhFromMps, mpsFromKmh, radFromDeg } from '../src/lib/units';
import { DriverControls, KEY_RETURN_RATE_RADPS, KEY_STEER_RATE_RADPS } from '../src/lib/input';
import { forwardPath } from '../src/lib/trace';

describe('units at the UI edge', () => {
  it('converts', () => {
    expect(kmhFromMps(10)).toBeCloseTo(36);
    expect(mpsFromKmh(60)).toBeCloseTo(16.667, 3);
    expect(degFromRad(Math.PI)).toBeCloseTo(180);
    expect(radFromDeg(90)).toBeCloseTo(Math.PI / 2);
    expect(formatLapTime(83.25)).toBe('1:23.3');
    expect(formatLapTime(5)).toBe('0:05.0');
    expect(formatLapTime(NaN)).toBe('–');
  });
});

describe('rumble', () => {
  it('scales with |torque| / torque max, either sign', () => {
    expect(rumbleFor(1.5, 3)!.strongMagnitude).toBeCloseTo(0.5);
    expect(rumbleFor(-3, 3)!.strongMagnitude).toBe(1);
    expect(rumbleFor(-3, 3)!.weakMagnitude).toBeCloseTo(1);
    expect(rumbleFor(9, 3)!.strongMagnitude).toBe(1);
  });
  it('stays still at rest and for nonsense', () => {
    expect(rumbleFor(0.01, 3)).toBeNull();
    expect(rumbleFor(NaN, 3)).toBeNull();
    expect(rumbleFor(1, 0)).toBeNull();
  });
});

describe('reconnect backoff', () => {
  it('doubles up to the cap, with jitter in the upper half', () => {
    const o = { base_ms: 250, max_ms: 8000 };
    expect(backoffDelay(0, { ...o, random: () => 0 })).toBe(125);
    expect(backoffDelay(0, { ...o, random: () => 0.999999 })).toBe(250);
    expect(backoffDelay(3, { ...o, random: () => 0.999999 })).toBe(2000);
    expect(backoffDelay(50, { ...o, random: () => 0 })).toBe(4000);
  });
});

describe('driver controls', () => {
  it('keys turn the hand left (positive) and it holds when released', () => {
    const c = new DriverControls();
    c.keyDown('ArrowLeft');
    c.update(0.1, []);
    expect(c.handAngle).toBeCloseTo(KEY_STEER_RATE_RADPS * 0.1);
    c.keyUp('ArrowLeft');
    c.update(0.1, []);
    expect(c.handAngle).toBeCloseTo(KEY_STEER_RATE_RADPS * 0.1 - KEY_RETURN_RATE_RADPS * 0.1);
    expect(c.message()).toMatchObject({ type: 'input', hand_angle_rad: c.handAngle });
  });
  it('a moved gamepad stick takes over steering; stick right steers right', () => {
    const axes = [0, 0, 0, 0];
    const pad = { index: 0, connected: true, mapping: 'standard', axes, buttons: Array.from({ length: 17 }, () => ({ value: 0, pressed: false, touched: false })) } as unknown as Gamepad;
    const c = new DriverControls();
    c.update(0.03, [pad]);
    expect(c.source).toBe('keyboard');
    axes[0] = 0.5;
    c.update(0.03, [pad]);
    expect(c.source).toBe('gamepad');
    const m = c.message();
    expect(m.steer_axis).toBeLessThan(0);
    expect(m.hand_angle_rad).toBeUndefined();
  });
  it('hands off sends a null hand angle', () => {
    const c = new DriverControls();
    c.setHandsOff(true);
    expect(c.message().hand_angle_rad).toBeNull();
  });
});

describe('path for an x-axis plot', () => {
  it('keeps forward progress only', () => {
    expect(forwardPath([0, 1, 1, 2, 1.5, 3], [0, 0.1, 0.1, 0.2, 9, 0.3])).toEqual([[0, 1, 2, 3], [0, 0.1, 0.2, 0.3]]);
  });
});

describe('events of a recording', () => {
  it('gives tick events their time, and the start and finish between ticks their tick\'s time (never "between ticks")', async () => {
    const { timedEvents, eventTimeText } = await import('../src/lib/trace');
    const tick = (time_s: number, events: unknown[]) => ({ time_s, events }) as never;
    const start = { kind: 'control', command: 'start' } as const;
    const hit = { kind: 'cone_hit', cone: 3, set: 0, x_m: 1, y_m: 2 } as const;
    const fin = { kind: 'control', command: 'finish' } as const;
    const got = timedEvents([tick(0, []), tick(1.5, [hit])], [start, hit, fin]);
    expect(got).toEqual([{ t_s: 0, event: start }, { t_s: 1.5, event: hit }, { t_s: 1.5, event: fin }]);
    expect(got.map((e) => eventTimeText(e))).toEqual(['0.00', '1.50', '1.50']);
  });
  it('places a pause, a watchdog trip and a resume between the ticks of the tick events around them', async () => {
    const { timedEvents, eventTimeText } = await import('../src/lib/trace');
    // 30 ticks, 0.1 s apart; a cone hit at tick 5 and one at tick 20.
    const hitA = { kind: 'cone_hit', cone: 1, set: 0, x_m: 1, y_m: 2 } as const;
    const hitB = { kind: 'cone_hit', cone: 2, set: 0, x_m: 3, y_m: 2 } as const;
    const ticks = Array.from({ length: 30 }, (_, i) => ({ time_s: i / 10, events: i === 5 ? [hitA] : i === 20 ? [hitB] : [] }) as never);
    const c = (command: string) => ({ kind: 'control', command }) as const;
    const stale = { kind: 'watchdog', state: 'paused' } as const;
    const got = timedEvents(ticks, [c('start'), hitA, c('pause'), stale, c('start'), hitB, c('finish')]);
    expect(got.map((e) => eventTimeText(e, 1))).toEqual(['0.0', '0.5', '0.5–2.0', '0.5–2.0', '0.5–2.0', '2.0', '2.9']);
    expect(got.every((e) => e.t_s != null)).toBe(true);
  });
});

describe('event labels', () => {
  it('names the trained speeds an event says the car left, in km/h', async () => {
    const { eventLabel } = await import('../src/lib/trace');
    // 22.22 m/s = 80 km/h; 4.18–16.66 m/s = 15–60 km/h.
    expect(eventLabel({ kind: 'outside_trained_speed', speed_mps: 22.22, range: { min_mps: 4.18, max_mps: 16.66 } })).toBe("80 km/h: outside the expert's 15–60 km/h");
    expect(eventLabel({ kind: 'inside_trained_speed', speed_mps: 4.2 })).toBe("15 km/h: back in the expert's speeds");
  });
});

describe('resets in a recording', () => {
  it('keep session time increasing and split the attempts', async () => {
    const { attempts, sessionTimes, timedEvents } = await import('../src/lib/trace');
    const tick = (time_s: number) => ({ time_s, events: [] }) as never;
    const ticks = [tick(0), tick(1 / 30), tick(2 / 30), tick(0), tick(1 / 30)];
    const t = sessionTimes(ticks);
    expect(t.map((v) => Math.round(v * 30))).toEqual([0, 1, 2, 3, 4]);
    expect(attempts(ticks)).toEqual([[0, 3], [3, 5]]);
    const reset = { kind: 'control', command: 'reset' } as const;
    expect(timedEvents(ticks, [reset])[0]!.t_s).toBeCloseTo(3 / 30);
  });
});
