import { describe, expect, it } from 'vitest';
import { applyAxisCalibration, applyPedalCalibration, makeAxisCalibration, mostMovedAxis } from '../src/lib/calibration';

describe('axis calibration', () => {
  it('maps centre, full left and full right to 0, +1 and −1 (left positive)', () => {
    const c = makeAxisCalibration(2, 0.1, -0.9, 0.95, 0);
    if (typeof c === 'string') throw new Error(c);
    expect(applyAxisCalibration(c, 0.1)).toBeCloseTo(0);
    expect(applyAxisCalibration(c, -0.9)).toBeCloseTo(1);
    expect(applyAxisCalibration(c, 0.95)).toBeCloseTo(-1);
    expect(applyAxisCalibration(c, -0.4)).toBeCloseTo(0.5);
    expect(applyAxisCalibration(c, 0.525)).toBeCloseTo(-0.5);
  });
  it('handles an inverted axis (left reads high)', () => {
    const c = makeAxisCalibration(0, 0, 1, -1, 0);
    if (typeof c === 'string') throw new Error(c);
    expect(applyAxisCalibration(c, 0.5)).toBeCloseTo(0.5);
    expect(applyAxisCalibration(c, -0.25)).toBeCloseTo(-0.25);
  });
  it('clamps beyond the calibrated ends and applies the dead zone', () => {
    const c = makeAxisCalibration(0, 0, -0.8, 0.8, 0.1);
    if (typeof c === 'string') throw new Error(c);
    expect(applyAxisCalibration(c, -1)).toBe(1);
    expect(applyAxisCalibration(c, 1)).toBe(-1);
    expect(applyAxisCalibration(c, 0.05)).toBeCloseTo(0);
    expect(applyAxisCalibration(c, -0.44)).toBeCloseTo(0.5);
  });
  it('refuses captures that cannot be a wheel', () => {
    expect(makeAxisCalibration(0, 0, 0.01, 0.9)).toBe('same_values');
    expect(makeAxisCalibration(0, 0, 0.6, 0.9)).toBe('left_right_same_side');
  });
  it('finds the axis that moved most, ignoring noise', () => {
    expect(mostMovedAxis([0, 0, -1], [0.05, 0.7, -1])).toEqual({ axis: 1, delta: 0.7 });
    expect(mostMovedAxis([0, 0], [0.1, -0.1])).toBeNull();
  });
  it('maps pedals from released to pressed', () => {
    expect(applyPedalCalibration({ axis: 3, released: 1, pressed: -1 }, 0)).toBeCloseTo(0.5);
    expect(applyPedalCalibration({ axis: 3, released: 1, pressed: -1 }, 1.2)).toBe(0);
  });
});
