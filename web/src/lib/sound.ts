//! What the drive page sounds like, as numbers: the engine note from the
//! car's speed through a five-speed gearbox, the tyre squeal from how close
//! the car is to the end of its grip, and the cues for a cone hit and a
//! missed gate. Pure: no WebAudio, no clock, no DOM — `render/audio.ts`
//! plays what these functions return, and the page shows the same values.
//! Every function gives finite numbers for any input: a speed that is not
//! a number silences the engine and the tyres; a negative speed is a car
//! standing (idle, no squeal); a pedal outside [0, 1] is clamped.
//!
//! **Engine.** A 4-cylinder car: engine rpm = wheel rpm × gear ratio ×
//! final drive, wheel rpm = speed / (2π · 0.31 m) · 60; gears 3.5, 2.0,
//! 1.35, 1.0, 0.8, final drive 4.1. The engine never turns slower than its
//! 800 rpm idle (below 6.5 km/h in 1st the clutch slips) nor faster
//! than its 6500 rpm limiter. An automatic shifts up when the gear would
//! turn faster than 2500 rpm at no load, 5500 rpm at full load (linear in
//! between), and down when it turns slower than 1300 rpm (a gap no step
//! between two gears can jump, so it never hunts; there is no kick-down).
//! Load is the throttle in a pedal session, off while braking; on cruise
//! (a speed command) it is 0.25 to hold the speed plus the car's measured
//! acceleration over 3 m/s² (the plant's default full-throttle
//! acceleration). The note's fundamental is the firing rate,
//! rpm / 60 × cylinders / 2 (two firings a revolution): 26.7 Hz at idle,
//! 183 Hz at 5500 rpm. A square an octave below (the crank rate) gives it
//! body; a low-pass at 250 Hz + f₀·(2 + 10·load) opens with the throttle.
//!
//! **Tyres.** The squeal follows a slip index, the larger of the lateral
//! acceleration over the grip (0.9 g: the plant's tyres saturate at
//! μ·g with μ = 1, and squeal before that) and the body slip beyond the
//! steering geometry's, |β − β_kin| over 6° (β = atan2(v_y, v_x), β_kin =
//! atan(l_r/L · tan δ), so a slow tight turn is not a slide, while a car
//! drifting at its limit is). Below 0.7 of the index (0.63 g) the tyres
//! are silent: normal driving, and the synthetic expert d1's slalom at
//! 40 km/h, whose peaks of 6.4 m/s² only whisper; from there the level
//! rises linearly to 1 at the limit. Below 2 m/s nothing squeals; the
//! level fades in up to 4 m/s.
//!
//! **Cues.** A cone hit is a short "thock" (a sine falling 170 → 55 Hz and
//! a noise click, 0.18 s); a lost gate (the car entered a cone set's area)
//! is a falling two-tone warning, 988 Hz then 740 Hz, 0.16 s each.

import { clamp } from './units';

/** The firing order does not matter here: the cylinders set the firings per revolution. */
export const CYLINDERS = 4;
/** Rolling radius of a 205/55 R16 tyre, m. */
export const WHEEL_RADIUS_M = 0.31;
/** Gear ratios, 1st to 5th. */
export const GEAR_RATIOS = [3.5, 2.0, 1.35, 1.0, 0.8] as const;
/** Final drive ratio. */
export const FINAL_DRIVE = 4.1;
/** The engine never turns slower than this (the clutch slips below), rpm. */
export const IDLE_RPM = 800;
/** The limiter, rpm. */
export const REDLINE_RPM = 6500;
/** Shift up above this at no load, rpm (an economical automatic). */
export const SHIFT_UP_LIGHT_RPM = 2500;
/** Shift up above this at full load, rpm. */
export const SHIFT_UP_FULL_RPM = 5500;
/**
 * Shift down below this, rpm. 1300 × the largest step between gears
 * (3.5 / 2.0 = 1.75) is 2275 < 2500, so a downshift never lands above an
 * upshift point and the box never hunts between two gears.
 */
export const DOWNSHIFT_RPM = 1300;
/** Holding a speed on cruise takes this much load. */
export const CRUISE_HOLD_LOAD = 0.25;
/** Acceleration that counts as full load on cruise, m/s² (the plant's default full-throttle value). */
export const FULL_LOAD_ACCEL_MPS2 = 3;
/** A speed difference over a longer gap between frames says nothing about acceleration, s. */
const MAX_ACCEL_GAP_S = 0.5;

/** Grip the squeal is full at, m/s² (0.9 g). */
export const GRIP_MPS2 = 0.9 * 9.81;
/** Body slip beyond the geometric one that counts as the limit, rad (6°). */
export const SLIP_LIMIT_RAD = (6 * Math.PI) / 180;
/** Below this fraction of the limit the tyres are silent. */
export const SQUEAL_ONSET = 0.7;
/** No squeal below this speed, m/s; it fades in over the next `SQUEAL_FADE_MPS`. */
export const SQUEAL_MIN_SPEED_MPS = 2;
export const SQUEAL_FADE_MPS = 2;

/** Engine mix: the gain at idle and no load, and what load and rpm add (peak 0.25: room for the tyres and cues). */
const ENGINE_GAIN_IDLE = 0.08;
const ENGINE_GAIN_PER_LOAD = 0.1;
const ENGINE_GAIN_PER_RPM_SPAN = 0.07;
/** Low-pass cutoff: a base plus harmonics of the fundamental that open with load, Hz. */
const CUTOFF_BASE_HZ = 250;
const CUTOFF_HARMONICS_NO_LOAD = 2;
const CUTOFF_HARMONICS_PER_LOAD = 10;
const CUTOFF_MAX_HZ = 8000;
/**
 * The tyre gain at full squeal. White noise through a band-pass of Q 5 keeps
 * about a tenth of its level, so this brings the squeal to about the
 * engine's loudness.
 */
export const TYRE_PEAK_GAIN = 2;
/** Band-pass centre of the squeal: rises from this with the level, Hz. */
export const TYRE_BASE_HZ = 900;
export const TYRE_HZ_PER_LEVEL = 500;
export const TYRE_Q = 5;

/**
 * Time constant of every continuous change (`setTargetAtTime`), s: a little
 * longer than a 30 Hz frame, so a value glides from one frame's target to
 * the next and never steps (a step clicks).
 */
export const GLIDE_S = 0.04;
/** Time constant of a fade to silence, s: silent within about 0.3 s. */
export const FADE_OUT_S = 0.06;
/** At most this many cues of one kind in one frame (three cones in one tick are not three times as loud). */
export const MAX_CUES_PER_FRAME = 3;

const finite = (v: number | null | undefined): number => (v != null && Number.isFinite(v) ? v : 0);

/** Wheel speed, rpm; negative or non-finite speeds are 0. */
export function wheelRpm(speed_mps: number): number {
  return (Math.max(0, finite(speed_mps)) / (2 * Math.PI * WHEEL_RADIUS_M)) * 60;
}

/** The number of gears. */
export const GEARS = GEAR_RATIOS.length;

/** Engine speed in gear `gear` (1-based) at `speed_mps` before idle and limiter, rpm. */
export function rpmInGear(speed_mps: number, gear: number): number {
  const ratio = GEAR_RATIOS[clamp(Math.round(finite(gear)), 1, GEARS) - 1] ?? 1;
  return wheelRpm(speed_mps) * ratio * FINAL_DRIVE;
}

/** The upshift point at `load` in [0, 1], rpm. */
export function shiftUpRpm(load: number): number {
  return SHIFT_UP_LIGHT_RPM + (SHIFT_UP_FULL_RPM - SHIFT_UP_LIGHT_RPM) * clamp(finite(load), 0, 1);
}

/**
 * The gear after this frame: from `prevGear` (null: choose afresh from 1st),
 * up while the gear would turn past the upshift point, down while it turns
 * below `DOWNSHIFT_RPM` and the gear below stays under the upshift point.
 */
export function selectGear(speed_mps: number, load: number, prevGear: number | null): number {
  let gear = prevGear == null || !Number.isFinite(prevGear) ? 1 : clamp(Math.round(prevGear), 1, GEARS);
  const up = shiftUpRpm(load);
  while (gear < GEARS && rpmInGear(speed_mps, gear) > up) gear++;
  while (gear > 1 && rpmInGear(speed_mps, gear) < DOWNSHIFT_RPM && rpmInGear(speed_mps, gear - 1) <= up) gear--;
  return gear;
}

/** Engine speed in `gear` at `speed_mps`, between idle and the limiter, rpm. */
export function engineRpm(speed_mps: number, gear: number): number {
  return clamp(rpmInGear(speed_mps, gear), IDLE_RPM, REDLINE_RPM);
}

/** The firing rate: the engine note's fundamental, Hz. */
export function firingHz(rpm: number): number {
  return (clamp(finite(rpm), 0, REDLINE_RPM) / 60) * (CYLINDERS / 2);
}

/** What the engine is asked for: the driver's pedals, or the cruise controller. */
export interface LoadInput {
  throttle: number;
  brake: number;
  /** Present on cruise (a speed profile or a constant speed). */
  speed_command_mps?: number | null;
}

/** Engine load in [0, 1] (see the module doc); `accel_mps2` is the car's measured acceleration. */
export function engineLoad(input: LoadInput, accel_mps2: number): number {
  if (input.speed_command_mps != null) return clamp(CRUISE_HOLD_LOAD + finite(accel_mps2) / FULL_LOAD_ACCEL_MPS2, 0, 1);
  if (finite(input.brake) > 0.05) return 0;
  return clamp(finite(input.throttle), 0, 1);
}

/** What the engine carries from one frame to the next. */
export interface EngineState {
  gear: number;
  speed_mps: number;
  time_s: number;
}

export interface EngineFrame {
  state: EngineState;
  gear: number;
  rpm: number;
  load: number;
  engine_hz: number;
  /** The car's speed was not a number: play nothing for this frame. */
  silent: boolean;
}

/** The engine at rest: 1st gear, idle. */
export function engineAtRest(): EngineFrame {
  return { state: { gear: 1, speed_mps: 0, time_s: 0 }, gear: 1, rpm: IDLE_RPM, load: 0, engine_hz: firingHz(IDLE_RPM), silent: false };
}

/**
 * One frame of the engine: the acceleration from the previous frame (0 on
 * the first frame, after a gap or when time went back), the load, the gear
 * and the note.
 */
export function engineStep(prev: EngineState | null, speed_mps: number, time_s: number, input: LoadInput): EngineFrame {
  const v = Math.max(0, finite(speed_mps));
  const t = finite(time_s);
  const dt = prev ? t - prev.time_s : 0;
  const accel = prev && dt > 0 && dt <= MAX_ACCEL_GAP_S ? (v - prev.speed_mps) / dt : 0;
  const load = engineLoad(input, accel);
  const gear = selectGear(v, load, prev && dt >= 0 ? prev.gear : null);
  const rpm = engineRpm(v, gear);
  return { state: { gear, speed_mps: v, time_s: t }, gear, rpm, load, engine_hz: firingHz(rpm), silent: !Number.isFinite(speed_mps) };
}

/** The car as the tyres hear it (a subset of the tick's `car`). */
export interface SlipInput {
  speed_mps: number;
  lateral_velocity_mps: number;
  lateral_accel_mps2: number;
  road_wheel_angle_rad: number;
}

/**
 * The slip index: 1 at the limit of grip (see the module doc).
 * `rear_share` is l_r / L, the centre of gravity's distance to the rear
 * axle over the wheelbase (from the served car dimensions).
 */
export function slipIndex(car: SlipInput, rear_share: number): number {
  const v = finite(car.speed_mps);
  if (v < SQUEAL_MIN_SPEED_MPS) return 0;
  const lateral = Math.abs(finite(car.lateral_accel_mps2)) / GRIP_MPS2;
  const beta = Math.atan2(finite(car.lateral_velocity_mps), v);
  const betaKin = Math.atan(clamp(finite(rear_share), 0, 1) * Math.tan(clamp(finite(car.road_wheel_angle_rad), -1.2, 1.2)));
  return Math.max(lateral, Math.abs(beta - betaKin) / SLIP_LIMIT_RAD);
}

/** l_r / L of the served car: where the centre of gravity sits on the wheelbase (0.5 without one). */
export function rearShareOf(car: { cg_to_front_axle_m: number; cg_to_rear_axle_m: number }): number {
  const l = finite(car.cg_to_front_axle_m) + finite(car.cg_to_rear_axle_m);
  return l > 0 ? clamp(finite(car.cg_to_rear_axle_m) / l, 0, 1) : 0.5;
}

/** The squeal's level in [0, 1]: 0 below the onset, 1 at the limit, faded in with speed. */
export function tyreLevel(car: SlipInput, rear_share: number): number {
  const s = slipIndex(car, rear_share);
  const fade = clamp((finite(car.speed_mps) - SQUEAL_MIN_SPEED_MPS) / SQUEAL_FADE_MPS, 0, 1);
  return clamp((s - SQUEAL_ONSET) / (1 - SQUEAL_ONSET), 0, 1) * fade;
}

/** Every value the audio graph is set to in one frame. */
export interface SoundTargets {
  gear: number;
  rpm: number;
  load: number;
  /** Sawtooth at the firing rate, Hz. */
  engine_hz: number;
  /** Square an octave below (the crank rate), Hz. */
  sub_hz: number;
  cutoff_hz: number;
  engine_gain: number;
  tyre_level: number;
  tyre_gain: number;
  tyre_hz: number;
  /** 1 when anything may sound, 0 when paused, muted, hidden… */
  master_gain: number;
}

/** The graph's settings for an engine frame and a squeal level; `audible` false silences every gain, a silent frame the engine's. */
export function soundTargets(engine: EngineFrame, tyre_level: number, audible: boolean): SoundTargets {
  const hz = finite(engine.engine_hz);
  const load = clamp(finite(engine.load), 0, 1);
  const rpmSpan = clamp((finite(engine.rpm) - IDLE_RPM) / (REDLINE_RPM - IDLE_RPM), 0, 1);
  const level = clamp(finite(tyre_level), 0, 1);
  const on = audible ? 1 : 0;
  const engineOn = engine.silent ? 0 : on;
  return {
    gear: engine.gear,
    rpm: finite(engine.rpm),
    load,
    engine_hz: hz,
    sub_hz: hz / 2,
    cutoff_hz: clamp(CUTOFF_BASE_HZ + hz * (CUTOFF_HARMONICS_NO_LOAD + CUTOFF_HARMONICS_PER_LOAD * load), CUTOFF_BASE_HZ, CUTOFF_MAX_HZ),
    engine_gain: engineOn * (ENGINE_GAIN_IDLE + ENGINE_GAIN_PER_LOAD * load + ENGINE_GAIN_PER_RPM_SPAN * rpmSpan),
    tyre_level: level,
    tyre_gain: on * TYRE_PEAK_GAIN * level,
    tyre_hz: TYRE_BASE_HZ + TYRE_HZ_PER_LEVEL * level,
    master_gain: on,
  };
}

/** When the drive page may make a sound. */
export interface Audibility {
  muted: boolean;
  /** The session is running (not created, paused or over). */
  running: boolean;
  connected: boolean;
  /** The tab is shown. */
  visible: boolean;
}

export function isAudible(a: Audibility): boolean {
  return !a.muted && a.running && a.connected && a.visible;
}

/** The kinds of cue. */
export type CueKind = 'cone' | 'gate';

/** Cues due for one frame, by kind. */
export interface CueCounts {
  cone: number;
  gate: number;
}

/**
 * The cues of one state frame: one per `cone_hit` event (or per cone the
 * running count grew by, if a frame with the event was skipped: a slow
 * client gets only the latest frame), one per `set_entered`, at most
 * `MAX_CUES_PER_FRAME` of each. `prev_cones_hit` greater than `cones_hit`
 * means the run was reset: no cue for that.
 */
export function cuesOf(events: ReadonlyArray<{ kind: string }>, cones_hit: number, prev_cones_hit: number): CueCounts {
  let cone = 0;
  let gate = 0;
  for (const e of events) {
    if (e.kind === 'cone_hit') cone++;
    else if (e.kind === 'set_entered') gate++;
  }
  const grown = Math.max(0, finite(cones_hit) - finite(prev_cones_hit));
  return { cone: Math.min(MAX_CUES_PER_FRAME, Math.max(cone, grown)), gate: Math.min(MAX_CUES_PER_FRAME, gate) };
}

/** One oscillator of a cue. */
export interface Tone {
  wave: 'sine' | 'square' | 'sawtooth' | 'triangle';
  /** From the cue's start, s. */
  start_s: number;
  duration_s: number;
  /** The pitch glides exponentially from `from_hz` to `to_hz` over the tone. */
  from_hz: number;
  to_hz: number;
  peak_gain: number;
  attack_s: number;
  /** `exponential`: decays from the peak at once (percussive); `linear`: holds, then releases over `release_s`. */
  decay: 'exponential' | 'linear';
  release_s: number;
}

/** A burst of the noise buffer through a low-pass. */
export interface NoiseBurst {
  start_s: number;
  duration_s: number;
  lowpass_hz: number;
  peak_gain: number;
}

export interface Cue {
  tones: readonly Tone[];
  noise: NoiseBurst | null;
}

/** A cone hit: a dull knock of a plastic cone against the bumper. */
export const CONE_THOCK: Cue = {
  tones: [{ wave: 'sine', start_s: 0, duration_s: 0.18, from_hz: 170, to_hz: 55, peak_gain: 0.6, attack_s: 0.003, decay: 'exponential', release_s: 0.18 }],
  noise: { start_s: 0, duration_s: 0.04, lowpass_hz: 1500, peak_gain: 0.3 },
};

/** A lost gate: a falling two-tone warning (B5 then F♯5), unlike anything the car makes. */
export const GATE_WARNING: Cue = {
  tones: [
    { wave: 'square', start_s: 0, duration_s: 0.16, from_hz: 988, to_hz: 988, peak_gain: 0.12, attack_s: 0.01, decay: 'linear', release_s: 0.03 },
    { wave: 'square', start_s: 0.2, duration_s: 0.16, from_hz: 740, to_hz: 740, peak_gain: 0.12, attack_s: 0.01, decay: 'linear', release_s: 0.03 },
  ],
  noise: null,
};

export const CUES: Readonly<Record<CueKind, Cue>> = { cone: CONE_THOCK, gate: GATE_WARNING };

/** How long a cue sounds, s. */
export function cueLength_s(cue: Cue): number {
  const ends = cue.tones.map((t) => t.start_s + t.duration_s);
  if (cue.noise) ends.push(cue.noise.start_s + cue.noise.duration_s);
  return Math.max(0, ...ends);
}

/** Fills `out` with white noise in [−1, 1) from `seed` (xorshift32: the same buffer every time). */
export function fillWhiteNoise(out: Float32Array, seed = 0x9e3779b9): Float32Array {
  let x = seed >>> 0 || 1;
  for (let i = 0; i < out.length; i++) {
    x ^= x << 13;
    x >>>= 0;
    x ^= x >>> 17;
    x ^= x << 5;
    x >>>= 0;
    out[i] = x / 0x80000000 - 1;
  }
  return out;
}

/** Root mean square of a block of samples (0 for none or for non-finite samples). */
export function rms(samples: ArrayLike<number>): number {
  let sum = 0;
  for (let i = 0; i < samples.length; i++) sum += finite(samples[i]) ** 2;
  return samples.length ? Math.sqrt(sum / samples.length) : 0;
}
