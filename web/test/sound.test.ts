// The drive page's sound as numbers (`lib/sound.ts`): the gearbox and the
// engine note, the tyre squeal, the cues, and the mute pref. Expected
// values are worked by hand from the constants in the module doc.
import { describe, expect, it } from 'vitest';
import {
  CONE_THOCK, DOWNSHIFT_RPM, GATE_WARNING, GEARS, IDLE_RPM, MAX_CUES_PER_FRAME, REDLINE_RPM, SHIFT_UP_FULL_RPM, SHIFT_UP_LIGHT_RPM,
  cueLength_s, cuesOf, engineAtRest, engineLoad, engineRpm, engineStep, fillWhiteNoise, firingHz, isAudible, rms, rpmInGear,
  rearShareOf, selectGear, slipIndex, soundTargets, tyreLevel, wheelRpm, type EngineFrame, type SlipInput,
} from '../src/lib/sound';
import { parseMuted } from '../src/lib/prefs';
import { mpsFromKmh, radFromDeg } from '../src/lib/units';

const kmh50 = mpsFromKmh(50);
const kmh40 = mpsFromKmh(40);
const pedals = (throttle: number, brake = 0) => ({ throttle, brake, speed_command_mps: null });
const cruise = (mps: number) => ({ throttle: 0, brake: 0, speed_command_mps: mps });

describe('the gearbox', () => {
  it('50 km/h in 3rd: 13.889 m/s / (2π · 0.31 m) · 60 = 427.84 wheel rpm; × 1.35 × 4.1 = 2368.1 rpm; / 30 = 78.94 Hz', () => {
    expect(wheelRpm(kmh50)).toBeCloseTo(427.84, 2);
    expect(rpmInGear(kmh50, 3)).toBeCloseTo(2368.07, 1);
    expect(firingHz(rpmInGear(kmh50, 3))).toBeCloseTo(78.94, 2);
    // The other gears at 50 km/h: × 3.5, 2.0, 1.0, 0.8, each × 4.1.
    expect([1, 2, 4, 5].map((g) => Math.round(rpmInGear(kmh50, g)))).toEqual([6139, 3508, 1754, 1403]);
  });
  it('chooses 3rd at 50 km/h off the throttle (1st 6139 and 2nd 3508 rpm are past 2500), 2nd flat out (3508 < 5500)', () => {
    expect(selectGear(kmh50, 0, null)).toBe(3);
    expect(selectGear(kmh50, 1, null)).toBe(2);
    expect(selectGear(kmh50, 0.5, null)).toBe(2); // half load shifts up at 4000 rpm: past 1st's 6139, not 2nd's 3508
  });
  it('idles at 800 rpm (26.67 Hz: 800 / 60 × 4 / 2) standing, and up to 6.5 km/h in 1st; the limiter holds 6500 rpm', () => {
    expect(engineRpm(0, 1)).toBe(IDLE_RPM);
    expect(firingHz(IDLE_RPM)).toBeCloseTo(26.667, 3);
    expect(engineRpm(mpsFromKmh(6.4), 1)).toBe(IDLE_RPM);
    expect(engineRpm(mpsFromKmh(6.6), 1)).toBeGreaterThan(IDLE_RPM);
    expect(engineRpm(100, 5)).toBe(REDLINE_RPM);
    const rest = engineAtRest();
    expect([rest.gear, rest.rpm, rest.engine_hz, rest.silent]).toEqual([1, IDLE_RPM, firingHz(IDLE_RPM), false]);
  });
  it('shifts monotonically: accelerating only ever shifts up, each shift at the upshift point, rpm rising within a gear', () => {
    for (const load of [0, 0.5, 1]) {
      const up = SHIFT_UP_LIGHT_RPM + (SHIFT_UP_FULL_RPM - SHIFT_UP_LIGHT_RPM) * load;
      let gear: number | null = null;
      let prev = { gear: 1, rpm: 0 };
      for (let v = 0; v <= 60; v += 0.05) {
        gear = selectGear(v, load, gear);
        const rpm = engineRpm(v, gear);
        expect(gear).toBeGreaterThanOrEqual(prev.gear);
        if (gear === prev.gear) expect(rpm).toBeGreaterThanOrEqual(prev.rpm);
        else expect(rpmInGear(v, prev.gear)).toBeGreaterThan(up); // shifted only past the point
        if (gear < GEARS) expect(rpm).toBeLessThanOrEqual(up);
        prev = { gear, rpm };
      }
      expect(gear).toBe(GEARS);
    }
  });
  it('slowing down only ever shifts down, below 1300 rpm, and never hunts (a second look changes nothing)', () => {
    let gear: number | null = GEARS;
    for (let v = 60; v >= 0; v -= 0.05) {
      const before: number = gear ?? GEARS;
      gear = selectGear(v, 0, gear);
      expect(gear).toBeLessThanOrEqual(before);
      if (gear < before) expect(rpmInGear(v, before)).toBeLessThan(DOWNSHIFT_RPM);
      expect(selectGear(v, 0, gear)).toBe(gear);
    }
    expect(gear).toBe(1);
  });
  it('has hysteresis: at 40 km/h, 4th (1403 rpm) is kept, 5th (1123 rpm) drops to 4th, 2nd (2807 rpm) goes up to 3rd', () => {
    expect(selectGear(kmh40, 0, 4)).toBe(4);
    expect(selectGear(kmh40, 0, 5)).toBe(4);
    expect(selectGear(kmh40, 0, 2)).toBe(3);
    expect(selectGear(kmh40, 0, null)).toBe(3);
  });
});

describe('engine load and the note', () => {
  it('is the throttle on pedals, nothing while braking; on cruise 0.25 plus acceleration / 3 m/s²', () => {
    expect(engineLoad(pedals(0.7), 0)).toBe(0.7);
    expect(engineLoad(pedals(0.7, 0.5), 0)).toBe(0);
    expect(engineLoad(cruise(11), 0)).toBe(0.25);
    expect(engineLoad(cruise(11), 1.5)).toBeCloseTo(0.75, 12);
    expect(engineLoad(cruise(11), 9)).toBe(1);
    expect(engineLoad(cruise(11), -3)).toBe(0);
  });
  it('measures the acceleration between frames: 0.1 m/s more in 1/30 s is 3 m/s², full load on cruise', () => {
    const a = engineStep(null, 10, 1, cruise(15));
    expect(a.load).toBe(0.25); // first frame: no acceleration known
    const b = engineStep(a.state, 10.1, 1 + 1 / 30, cruise(15));
    expect(b.load).toBeCloseTo(1, 9);
    // After a gap (or time going back) the acceleration is not guessed.
    expect(engineStep(a.state, 12, 3, cruise(15)).load).toBe(0.25);
    expect(engineStep(a.state, 12, 0.5, cruise(15)).load).toBe(0.25);
  });
  it('opens the low-pass with the throttle: at idle 250 + 26.67 × 2 = 303 Hz off it, 250 + 26.67 × 12 = 570 Hz flat out', () => {
    const idle = (load: number): EngineFrame => ({ ...engineAtRest(), load });
    expect(soundTargets(idle(0), 0, true).cutoff_hz).toBeCloseTo(303.33, 2);
    expect(soundTargets(idle(1), 0, true).cutoff_hz).toBeCloseTo(570, 2);
    const t = soundTargets(engineStep(null, kmh50, 0, pedals(0)), 0, true);
    expect(t.gear).toBe(3);
    expect(t.engine_hz).toBeCloseTo(78.94, 2);
    expect(t.sub_hz).toBeCloseTo(78.94 / 2, 2);
    expect(t.engine_gain).toBeGreaterThan(0);
  });
  it('silences every gain when not audible, and keeps the pitch where it was (to glide on from)', () => {
    const t = soundTargets(engineStep(null, kmh50, 0, pedals(1)), 1, false);
    expect([t.engine_gain, t.tyre_gain, t.master_gain]).toEqual([0, 0, 0]);
    expect(t.engine_hz).toBeGreaterThan(0);
  });
  it('gives finite numbers for nonsense: a NaN speed is silence, a negative one standing (idle), NaN pedals no load', () => {
    const f = engineStep(null, NaN, NaN, { throttle: NaN, brake: NaN, speed_command_mps: null });
    expect([f.rpm, f.gear, f.load, f.silent]).toEqual([IDLE_RPM, 1, 0, true]);
    const quiet = soundTargets(f, NaN, true);
    for (const v of Object.values(quiet)) expect(Number.isFinite(v)).toBe(true);
    expect([quiet.engine_gain, quiet.tyre_gain]).toEqual([0, 0]);
    const back = engineStep(f.state, 10, 1, pedals(0));
    expect(back.silent).toBe(false); // the next good frame sounds again
    const reverse = engineStep(null, -5, 0, pedals(-1));
    expect([reverse.rpm, reverse.load, reverse.silent]).toEqual([IDLE_RPM, 0, false]);
    expect(engineStep(f.state, Infinity, 1, cruise(NaN)).rpm).toBe(IDLE_RPM);
    const t = soundTargets({ state: f.state, gear: 1, rpm: NaN, load: NaN, engine_hz: NaN, silent: false }, NaN, true);
    for (const v of Object.values(t)) expect(Number.isFinite(v)).toBe(true);
    expect(t.tyre_gain).toBe(0);
    expect(wheelRpm(-3)).toBe(0);
    expect(firingHz(NaN)).toBe(0);
  });
});

describe('tyre squeal', () => {
  const car = (p: Partial<SlipInput>): SlipInput => ({ speed_mps: 15, lateral_velocity_mps: 0, lateral_accel_mps2: 0, road_wheel_angle_rad: 0, ...p });
  const share = 0.5;
  const g = 9.81;
  it('is silent driving straight and in normal cornering: 0.5 g is 4.905 / 8.829 = 0.56 of the grip, under the 0.7 onset', () => {
    expect(tyreLevel(car({}), share)).toBe(0);
    expect(slipIndex(car({ lateral_accel_mps2: 0.5 * g }), share)).toBeCloseTo(0.5556, 4);
    expect(tyreLevel(car({ lateral_accel_mps2: -0.5 * g }), share)).toBe(0);
  });
  it('rises linearly from the onset to 1 at 0.9 g, and stays 1 past it', () => {
    expect(tyreLevel(car({ lateral_accel_mps2: 0.85 * 0.9 * g }), share)).toBeCloseTo(0.5, 9); // (0.85 − 0.7) / 0.3
    expect(tyreLevel(car({ lateral_accel_mps2: 0.7 * 0.9 * g - 0.01 }), share)).toBe(0);
    expect(tyreLevel(car({ lateral_accel_mps2: -0.9 * g }), share)).toBeCloseTo(1, 9);
    expect(tyreLevel(car({ lateral_accel_mps2: 1.2 * g }), share)).toBe(1);
  });
  it('squeals fully when the body slips 6° beyond the steering geometry (a slide)', () => {
    const v = 15;
    expect(tyreLevel(car({ speed_mps: v, lateral_velocity_mps: -v * Math.tan(radFromDeg(6)) }), share)).toBeCloseTo(1, 9);
    expect(tyreLevel(car({ speed_mps: v, lateral_velocity_mps: v * Math.tan(radFromDeg(3)) }), share)).toBe(0); // 0.5 of the limit
  });
  it('does not take a slow tight turn for a slide: β equal to β_kin = atan(l_r/L · tan δ) is no slip', () => {
    const delta = 0.35; // 20° at the road wheels
    const betaKin = Math.atan(share * Math.tan(delta)); // 10.3°: over the 6° limit if counted
    const turn = car({ speed_mps: 5, road_wheel_angle_rad: delta, lateral_velocity_mps: 5 * Math.tan(betaKin), lateral_accel_mps2: 2 });
    expect(slipIndex(turn, share)).toBeCloseTo(2 / (0.9 * g), 9);
    expect(tyreLevel(turn, share)).toBe(0);
  });
  it('fades in with speed: nothing below 2 m/s, half at 3 m/s, all from 4 m/s', () => {
    const limit = { lateral_accel_mps2: g };
    expect(tyreLevel(car({ ...limit, speed_mps: 1.5 }), share)).toBe(0);
    expect(tyreLevel(car({ ...limit, speed_mps: 3 }), share)).toBeCloseTo(0.5, 9);
    expect(tyreLevel(car({ ...limit, speed_mps: 4 }), share)).toBe(1);
    expect(tyreLevel(car({ ...limit, speed_mps: 0, lateral_velocity_mps: 0.01 }), share)).toBe(0);
  });
  it('is 0 for nonsense: NaN or negative speed, NaN slip', () => {
    expect(tyreLevel({ speed_mps: NaN, lateral_velocity_mps: NaN, lateral_accel_mps2: NaN, road_wheel_angle_rad: NaN }, NaN)).toBe(0);
    expect(tyreLevel(car({ speed_mps: -10, lateral_accel_mps2: g }), share)).toBe(0);
    expect(tyreLevel(car({ lateral_accel_mps2: NaN, lateral_velocity_mps: NaN }), share)).toBe(0);
  });
  it("takes l_r / L from the served car: 1.5 / (1.2 + 1.5) = 0.556; a car without a wheelbase is balanced", () => {
    expect(rearShareOf({ cg_to_front_axle_m: 1.2, cg_to_rear_axle_m: 1.5 })).toBeCloseTo(0.5556, 4);
    expect(rearShareOf({ cg_to_front_axle_m: 0, cg_to_rear_axle_m: 0 })).toBe(0.5);
  });
});

describe('cues', () => {
  it('one per cone hit and per set entered; a skipped frame is caught up from the running count, never counted twice', () => {
    expect(cuesOf([{ kind: 'cone_hit' }, { kind: 'cone_hit' }, { kind: 'set_entered' }, { kind: 'off_road' }], 4, 2)).toEqual({ cone: 2, gate: 1 });
    expect(cuesOf([], 3, 1)).toEqual({ cone: 2, gate: 0 });
    expect(cuesOf([{ kind: 'cone_hit' }], 3, 2)).toEqual({ cone: 1, gate: 0 });
    expect(cuesOf([], 0, 5)).toEqual({ cone: 0, gate: 0 }); // a reset
    expect(cuesOf([], 20, 0).cone).toBe(MAX_CUES_PER_FRAME);
    expect(cuesOf([], NaN, NaN)).toEqual({ cone: 0, gate: 0 });
  });
  it('a thock is short and percussive, the gate warning two tones of different pitch', () => {
    expect(cueLength_s(CONE_THOCK)).toBeCloseTo(0.18, 9);
    expect(CONE_THOCK.tones.every((t) => t.decay === 'exponential' && t.to_hz < t.from_hz)).toBe(true);
    expect(GATE_WARNING.tones).toHaveLength(2);
    const [a, b] = GATE_WARNING.tones;
    expect(a!.from_hz).toBeGreaterThan(b!.from_hz);
    expect(b!.start_s).toBeGreaterThanOrEqual(a!.start_s + a!.duration_s);
    expect(cueLength_s(GATE_WARNING)).toBeCloseTo(0.36, 9);
  });
});

describe('when sound may play', () => {
  it('only running, connected, shown and not muted', () => {
    const on = { muted: false, running: true, connected: true, visible: true };
    expect(isAudible(on)).toBe(true);
    for (const k of ['running', 'connected', 'visible'] as const) expect(isAudible({ ...on, [k]: false })).toBe(false);
    expect(isAudible({ ...on, muted: true })).toBe(false);
  });
  it('the mute pref: only "true" mutes, sound on by default', () => {
    expect(parseMuted('true')).toBe(true);
    for (const v of [null, undefined, '', 'false', '1', 'yes']) expect(parseMuted(v)).toBe(false);
  });
});

describe('noise and level', () => {
  it('white noise in [−1, 1), centred, the same buffer every time', () => {
    const a = fillWhiteNoise(new Float32Array(48000));
    expect(Math.min(...a)).toBeGreaterThanOrEqual(-1);
    expect(Math.max(...a)).toBeLessThan(1);
    expect(Math.abs(a.reduce((s, v) => s + v, 0) / a.length)).toBeLessThan(0.02);
    expect(rms(a)).toBeCloseTo(1 / Math.sqrt(3), 2); // uniform on [−1, 1]
    expect(fillWhiteNoise(new Float32Array(16))).toEqual(fillWhiteNoise(new Float32Array(16)));
  });
  it('RMS: a full-scale square is 1, nothing is 0, NaN counts as silence', () => {
    expect(rms([1, -1, 1, -1])).toBe(1);
    expect(rms([])).toBe(0);
    expect(rms([NaN, 0])).toBe(0);
  });
});
