//! The driver's controls, merged from keyboard, pointer drag on the wheel
//! widget and a gamepad or wheel (Gamepad API). Whichever device moved last
//! steers. Produces the `input` message the server expects each tick.
//!
//! Keyboard steering is a hand on the wheel: a held ← or → turns it at the
//! key rate (tunable, human-like: see `KEY_STEER_RATES_DEGPS`); released,
//! the hand holds its angle, drifting back to centre only slowly
//! (`KEY_RETURN_RATE_RADPS`), so an angle is held without tapping; C
//! brings it back to centre at the key rate.

import { applyAxisCalibration, applyPedalCalibration, type AxisCalibration, type PedalCalibration, DEFAULT_STEER } from './calibration';
import { clamp, radFromDeg } from './units';
import type { ClientMsg } from '../api/types';

export type SteerSource = 'keyboard' | 'pointer' | 'gamepad' | 'hands_off';

/** The driver's `input` frame (generated from the server's `ClientMsg`). */
export type InputMessage = Extract<ClientMsg, { type: 'input' }>;

/**
 * Keyboard steering rates to choose from, °/s. A driver's hands turn a
 * wheel at roughly 100–300 °/s in a brisk manoeuvre; 180 °/s takes the
 * hand to a slalom's ±90° in half a second.
 */
export const KEY_STEER_RATES_DEGPS = [90, 180, 270] as const;
/** The default keyboard steering rate (while ← or → is held), °/s and rad/s. */
export const KEY_STEER_RATE_DEGPS = 180;
export const KEY_STEER_RATE_RADPS = radFromDeg(KEY_STEER_RATE_DEGPS);
/**
 * With no steering key held the hand drifts back to centre this slowly,
 * rad/s (10 °/s): a held 90° loses a ninth in a second, so an angle is held
 * through a bend, yet a run never ends with the wheel forgotten turned.
 */
export const KEY_RETURN_RATE_RADPS = radFromDeg(10);
/** Furthest the keyboard or pointer may turn the hand (the wheel's lock is ±450°). */
export const HAND_LIMIT_RAD = radFromDeg(450);
/** Pedal ramp for keys: 0 → 1 in this time, s. */
export const KEY_PEDAL_RAMP_S = 0.3;
/** A gamepad axis must move this far from its last value to take over steering. */
const GAMEPAD_TAKEOVER = 0.04;

export interface GamepadSetup {
  steer: AxisCalibration;
  throttle: PedalCalibration | null;
  brake: PedalCalibration | null;
  /**
   * A wheel's rotation lock to lock, degrees: its calibrated axis then maps
   * to the wheel's true angle (±range/2, no dead zone) and is sent as the
   * hand angle. Absent or null for a gamepad stick, whose ±1 maps to the
   * server's `steer_axis` range (±180°).
   */
  range_deg?: number | null;
}

/** Rotation ranges a wheel's calibration accepts, degrees lock to lock. */
export const WHEEL_RANGE_MIN_DEG = 90;
export const WHEEL_RANGE_MAX_DEG = 1080;

/** A typed rotation range, or null (a stick) when empty or out of range. */
export function wheelRangeOf(text: string): number | null {
  const v = Number(text);
  return text.trim() !== '' && Number.isFinite(v) && v >= WHEEL_RANGE_MIN_DEG && v <= WHEEL_RANGE_MAX_DEG ? v : null;
}

export const DEFAULT_GAMEPAD: GamepadSetup = { steer: DEFAULT_STEER, throttle: null, brake: null };

const KEYS_LEFT = new Set(['ArrowLeft', 'KeyA']);
const KEYS_RIGHT = new Set(['ArrowRight', 'KeyD']);
const KEYS_THROTTLE = new Set(['ArrowUp', 'KeyW']);
const KEYS_BRAKE = new Set(['ArrowDown', 'KeyS']);
const KEYS_CENTRE = new Set(['KeyC']);

/** Which steering keys are held. */
export interface SteerKeys {
  left: boolean;
  right: boolean;
  centre: boolean;
}

/**
 * The keyboard hand after `dt_s`: ← or → alone turns it at `rate_radps`
 * (to ±`HAND_LIMIT_RAD`); C alone brings it towards centre at `rate_radps`;
 * nothing (or ← and → together) lets it drift to centre at
 * `KEY_RETURN_RATE_RADPS`. Never overshoots centre.
 */
export function keySteer(angle_rad: number, keys: SteerKeys, dt_s: number, rate_radps = KEY_STEER_RATE_RADPS): number {
  if (keys.left !== keys.right) return clamp(angle_rad + (keys.left ? 1 : -1) * rate_radps * dt_s, -HAND_LIMIT_RAD, HAND_LIMIT_RAD);
  const step = (keys.centre ? rate_radps : KEY_RETURN_RATE_RADPS) * dt_s;
  return Math.abs(angle_rad) <= step ? 0 : angle_rad - Math.sign(angle_rad) * step;
}

export class DriverControls {
  source: SteerSource = 'keyboard';
  /** Hand angle for keyboard and pointer, rad, positive = left. */
  handAngle = 0;
  throttle = 0;
  brake = 0;
  /** Normalised steering from the gamepad, positive = left. */
  steerAxis = 0;
  gamepad: GamepadSetup = DEFAULT_GAMEPAD;
  gamepadIndex: number | null = null;
  /** Keyboard steering rate, rad/s (the drive page lets the driver choose it). */
  keyRate_radps = KEY_STEER_RATE_RADPS;
  private readonly held = new Set<string>();
  private lastPadSteer: number | null = null;
  private padPedals = false;

  keyDown(code: string): boolean {
    if (![KEYS_LEFT, KEYS_RIGHT, KEYS_THROTTLE, KEYS_BRAKE, KEYS_CENTRE].some((s) => s.has(code))) return false;
    this.held.add(code);
    if (KEYS_LEFT.has(code) || KEYS_RIGHT.has(code) || KEYS_CENTRE.has(code)) this.source = 'keyboard';
    if (KEYS_THROTTLE.has(code) || KEYS_BRAKE.has(code)) this.padPedals = false;
    return true;
  }

  keyUp(code: string): void {
    this.held.delete(code);
  }

  releaseAll(): void {
    this.held.clear();
  }

  /** Pointer drag sets the hand directly. */
  setPointerAngle(rad: number): void {
    this.source = 'pointer';
    this.handAngle = clamp(rad, -HAND_LIMIT_RAD, HAND_LIMIT_RAD);
  }

  /** Makes the gamepad the steering device (after calibration). */
  useGamepad(index: number, setup: GamepadSetup): void {
    this.gamepadIndex = index;
    this.gamepad = setup;
    this.source = 'gamepad';
    this.lastPadSteer = null;
  }

  setHandsOff(off: boolean): void {
    this.source = off ? 'hands_off' : 'keyboard';
  }

  /** Advances key ramps by `dt_s` and reads the gamepad (`pads` from `navigator.getGamepads()`). */
  update(dt_s: number, pads: ReadonlyArray<Gamepad | null>): void {
    const has = (s: Set<string>) => [...s].some((k) => this.held.has(k));
    if (this.source === 'keyboard') {
      this.handAngle = keySteer(this.handAngle, { left: has(KEYS_LEFT), right: has(KEYS_RIGHT), centre: has(KEYS_CENTRE) }, dt_s, this.keyRate_radps);
    }
    const ramp = dt_s / KEY_PEDAL_RAMP_S;
    if (!this.padPedals) {
      this.throttle = clamp(this.throttle + (has(KEYS_THROTTLE) ? ramp : -2 * ramp), 0, 1);
      this.brake = clamp(this.brake + (has(KEYS_BRAKE) ? ramp : -2 * ramp), 0, 1);
    }
    this.readGamepad(pads);
  }

  private readGamepad(pads: ReadonlyArray<Gamepad | null>): void {
    const pad = this.gamepadIndex != null ? pads[this.gamepadIndex] : pads.find((p) => p != null && p.connected);
    if (!pad) {
      if (this.source === 'gamepad') this.source = 'keyboard';
      this.lastPadSteer = null;
      return;
    }
    this.gamepadIndex = pad.index;
    const raw = pad.axes[this.gamepad.steer.axis];
    if (raw !== undefined) {
      const range = this.gamepad.range_deg;
      // A wheel's true angle has no dead zone (2 % of a 900° wheel's half is 9°).
      const v = applyAxisCalibration(range ? { ...this.gamepad.steer, deadzone: 0 } : this.gamepad.steer, raw);
      if (this.lastPadSteer == null) this.lastPadSteer = v;
      else if (Math.abs(v - this.lastPadSteer) > GAMEPAD_TAKEOVER) this.source = 'gamepad';
      if (this.source === 'gamepad') this.lastPadSteer = v;
      this.steerAxis = v;
    }
    const t = this.pedal(pad, this.gamepad.throttle, 7);
    const b = this.pedal(pad, this.gamepad.brake, 6);
    if (t > 0.02 || b > 0.02) this.padPedals = true;
    if (this.padPedals) {
      this.throttle = t;
      this.brake = b;
    }
  }

  private pedal(pad: Gamepad, cal: PedalCalibration | null, standardButton: number): number {
    if (cal) {
      const raw = pad.axes[cal.axis];
      return raw === undefined ? 0 : applyPedalCalibration(cal, raw);
    }
    return pad.mapping === 'standard' ? clamp(pad.buttons[standardButton]?.value ?? 0, 0, 1) : 0;
  }

  /** The message for this tick. */
  message(): InputMessage {
    const pedals = { throttle: this.throttle, brake: this.brake };
    switch (this.source) {
      case 'gamepad': {
        const range = this.gamepad.range_deg;
        if (range) {
          const angle = clamp(this.steerAxis, -1, 1) * radFromDeg(range) * 0.5;
          return { type: 'input', hand_angle_rad: clamp(angle, -HAND_LIMIT_RAD, HAND_LIMIT_RAD), ...pedals };
        }
        return { type: 'input', steer_axis: clamp(this.steerAxis, -1, 1), ...pedals };
      }
      case 'hands_off':
        return { type: 'input', hand_angle_rad: null, ...pedals };
      default:
        return { type: 'input', hand_angle_rad: this.handAngle, ...pedals };
    }
  }
}
