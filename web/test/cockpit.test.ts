// The driver's-eye view's frame map, the keyboard steering model, the
// replay's pose and clock, and the review's chart helpers.
import { describe, expect, it } from 'vitest';
import { Euler, Vector3 } from 'three';
import { CAMERA_YAW_BACKWARD_RAD, CAMERA_YAW_FORWARD_RAD, threeFromCourse } from '../src/render/frame';
import { DriverControls, HAND_LIMIT_RAD, KEY_RETURN_RATE_RADPS, keySteer, wheelRangeOf } from '../src/lib/input';
import { degFromRad, radFromDeg } from '../src/lib/units';
import { ReplayClock, hitsBy, poseAt, tickIndexAt } from '../src/lib/replay';
import { RENDER_SCALES, RenderScale } from '../src/render/render-scale';
import { layoutLabels, markersNear } from '../src/plots/labels';
import { torqueAxisRange } from '../src/plots/scales';
import { columns, unwrappedDeg } from '../src/lib/trace';
import { wheelLegendEntries } from '../src/views/drive/hud';
import { WHEEL_COLORS } from '../src/render/wheel';
import { needleDeg } from '../src/render/speedometer';
import { parseKeyRate, parseView } from '../src/lib/prefs';

const v3 = (p: { x: number; y: number; z: number }) => new Vector3(p.x, p.y, p.z);
/** A course direction (forward `fx`, left `fy`, up `fz`) in three's frame, through the one map. */
const dir = (fx: number, fy: number, fz: number) => v3(threeFromCourse(fx, fy, fz));

describe('course frame (ISO 8855) to three.js', () => {
  it('sends x forward, y left, z up to a right-handed y-up frame', () => {
    expect(v3(threeFromCourse(1, 0, 0)).toArray()).toEqual([1, 0, -0]);
    expect(v3(threeFromCourse(0, 1, 0)).toArray()).toEqual([0, 0, -1]);
    expect(v3(threeFromCourse(0, 0, 1)).toArray()).toEqual([0, 1, -0]);
    // A rotation, not a mirror: x × y = z holds after the map.
    expect(dir(1, 0, 0).cross(dir(0, 1, 0)).distanceTo(dir(0, 0, 1))).toBeCloseTo(0, 12);
    expect(threeFromCourse(12.5, -3, 0.4)).toEqual({ x: 12.5, y: 0.4, z: 3, yaw_rad: 0 });
  });
  it('turns a heading (from +x, counter-clockwise seen from above) into the same yaw about +Y', () => {
    for (const heading of [0, 0.3, Math.PI / 2, -2, Math.PI]) {
      const p = threeFromCourse(0, 0, 0, heading);
      const forward = new Vector3(1, 0, 0).applyEuler(new Euler(0, p.yaw_rad, 0));
      const expected = dir(Math.cos(heading), Math.sin(heading), 0);
      expect(forward.distanceTo(expected)).toBeCloseTo(0, 12);
    }
    // Heading +90° faces the course's left.
    const left = new Vector3(1, 0, 0).applyEuler(new Euler(0, threeFromCourse(0, 0, 0, Math.PI / 2).yaw_rad, 0));
    expect(left.distanceTo(dir(0, 1, 0))).toBeCloseTo(0, 12);
  });
  it('points a camera (which looks down its −Z) forward along the car, and the mirror back', () => {
    const look = (yaw: number) => new Vector3(0, 0, -1).applyEuler(new Euler(0, yaw, 0, 'YXZ'));
    expect(look(CAMERA_YAW_FORWARD_RAD).distanceTo(dir(1, 0, 0))).toBeCloseTo(0, 12);
    expect(look(CAMERA_YAW_BACKWARD_RAD).distanceTo(dir(-1, 0, 0))).toBeCloseTo(0, 12);
  });
});

describe('keyboard steering holds its angle', () => {
  const tick = 1 / 30;
  const none = { left: false, right: false, centre: false };
  const left = { ...none, left: true };
  it('turns at the key rate while held: 15 ticks of ← at 180 °/s is 90°', () => {
    let a = 0;
    for (let i = 0; i < 15; i++) a = keySteer(a, left, tick, radFromDeg(180));
    expect(degFromRad(a)).toBeCloseTo(90, 9);
  });
  it('released, keeps the angle but for a slow 10 °/s drift: 30 ticks later 90° is 80°', () => {
    expect(degFromRad(KEY_RETURN_RATE_RADPS)).toBeCloseTo(10, 12);
    let a = radFromDeg(90);
    for (let i = 0; i < 30; i++) a = keySteer(a, none, tick, radFromDeg(180));
    expect(degFromRad(a)).toBeCloseTo(80, 9);
    // The old model self-centred at 360 °/s: it would be 0 after 8 ticks. Now 8 ticks lose 8/3°.
    let b = radFromDeg(90);
    for (let i = 0; i < 8; i++) b = keySteer(b, none, tick);
    expect(degFromRad(b)).toBeCloseTo(90 - 8 / 3, 9);
  });
  it('C centres at the key rate without overshooting: 80° → 20° in 10 ticks, then 0', () => {
    let a = radFromDeg(80);
    const c = { ...none, centre: true };
    for (let i = 0; i < 10; i++) a = keySteer(a, c, tick, radFromDeg(180));
    expect(degFromRad(a)).toBeCloseTo(20, 9);
    for (let i = 0; i < 4; i++) a = keySteer(a, c, tick, radFromDeg(180));
    expect(a).toBe(0);
    // From the right too.
    expect(keySteer(radFromDeg(-3), c, tick, radFromDeg(180))).toBe(0);
  });
  it('→ turns right (negative), both keys together do not steer, and the lock is ±450°', () => {
    expect(degFromRad(keySteer(0, { ...none, right: true }, 0.5, radFromDeg(90)))).toBeCloseTo(-45, 9);
    expect(degFromRad(keySteer(radFromDeg(30), { left: true, right: true, centre: false }, 1))).toBeCloseTo(20, 9);
    expect(keySteer(radFromDeg(440), left, 1)).toBe(HAND_LIMIT_RAD);
  });
  it('drives the controls\' hand angle from held keys at the chosen rate', () => {
    const c = new DriverControls();
    c.keyRate_radps = radFromDeg(90);
    c.keyDown('ArrowLeft');
    for (let i = 0; i < 30; i++) c.update(tick, []);
    expect(degFromRad(c.handAngle)).toBeCloseTo(90, 6);
    c.keyUp('ArrowLeft');
    for (let i = 0; i < 15; i++) c.update(tick, []);
    expect(degFromRad(c.handAngle)).toBeCloseTo(85, 6);
    expect(degFromRad(c.message().hand_angle_rad ?? NaN)).toBeCloseTo(85, 6);
    c.keyDown('KeyC');
    for (let i = 0; i < 40; i++) c.update(tick, []);
    expect(c.handAngle).toBe(0);
  });
});

describe("a wheel through the Gamepad API steers at its true angle", () => {
  const tick = 1 / 30;
  // Axis 0: centre 0, full left −1, full right +1 (as many wheels report it).
  const steer = { axis: 0, center: 0, left: -1, right: 1, deadzone: 0.02 };
  const pad = (x: number) => ({ index: 0, connected: true, mapping: '', axes: [x], buttons: [] }) as unknown as Gamepad;
  const drive = (range_deg: number | null, x: number) => {
    const c = new DriverControls();
    c.useGamepad(0, { steer, throttle: null, brake: null, range_deg });
    c.update(tick, [pad(0)]);
    c.update(tick, [pad(x)]);
    return c.message();
  };
  it('a 900° wheel turned a quarter of its way left is at +225°, full right at −450°', () => {
    expect(degFromRad(drive(900, -0.5).hand_angle_rad ?? NaN)).toBeCloseTo(225, 9);
    expect(degFromRad(drive(900, 1).hand_angle_rad ?? NaN)).toBeCloseTo(-450, 9);
    // No dead zone for a wheel: 1 % of the way is 4.5°, not 0.
    expect(degFromRad(drive(900, -0.01).hand_angle_rad ?? NaN)).toBeCloseTo(4.5, 9);
    expect(degFromRad(drive(270, -1).hand_angle_rad ?? NaN)).toBeCloseTo(135, 9);
  });
  it('a stick (no range) still sends the normalised axis', () => {
    expect(drive(null, -0.5)).toMatchObject({ steer_axis: expect.closeTo(0.5, 1) });
    expect(drive(null, -0.5).hand_angle_rad).toBeUndefined();
  });
  it('a typed range is a wheel only within 90–1080°', () => {
    expect(wheelRangeOf('900')).toBe(900);
    expect(wheelRangeOf('')).toBeNull();
    expect(wheelRangeOf('45')).toBeNull();
    expect(wheelRangeOf('NaN')).toBeNull();
  });
});

describe('remembered choices', () => {
  it('read back a stored view and key rate, defaulting on anything else', () => {
    expect(parseView('eye')).toBe('eye');
    expect(parseView('top')).toBe('top');
    expect(parseView(null)).toBe('top');
    expect(parseView('3d')).toBe('top');
    expect(parseKeyRate('270')).toBe(270);
    expect(parseKeyRate('1000')).toBe(180);
    expect(parseKeyRate(null)).toBe(180);
  });
});

/** Ticks of two attempts: x = 10 m/s × time, y = attempt number, heading grows 0.1 rad per tick. */
function twoAttempts() {
  const mk = (time_s: number, x: number, y: number, heading: number, events: unknown[] = []) =>
    ({ time_s, car: { x_m: x, y_m: y, heading_rad: heading, speed_mps: 10, road_wheel_angle_rad: 0, lateral_accel_mps2: 0 }, wheel: { angle_rad: 0, guidance_torque_nm: 0 }, input: { throttle: 0, brake: 0 }, authority: 0, events }) as never;
  const hit = (cone: number) => ({ kind: 'cone_hit', cone, x_m: 0, y_m: 0 });
  return [
    mk(0, 0, 0, 0), mk(0.1, 1, 0, 0.1, [hit(4)]), mk(0.2, 2, 0, 0.2),
    mk(0, 0, 1, 0), mk(0.1, 1, 1, 0.1), mk(0.2, 2, 1, 0.2, [hit(7)]),
  ];
}

describe('replay', () => {
  const times = [0, 0.1, 0.2, 0.3, 0.4, 0.5];
  it('finds the tick at or before a time', () => {
    expect(tickIndexAt(times, -1)).toBe(0);
    expect(tickIndexAt(times, 0.25)).toBe(2);
    expect(tickIndexAt(times, 0.3)).toBe(3);
    expect(tickIndexAt(times, 9)).toBe(5);
    expect(tickIndexAt([], 1)).toBe(0);
  });
  it('interpolates within an attempt and never across a reset', () => {
    const ticks = twoAttempts();
    expect(poseAt(ticks, times, 0.15)!.x_m).toBeCloseTo(1.5, 12);
    // 0.25 s lies between the last tick of attempt 1 (x = 2) and the first of attempt 2 (x = 0): hold the last.
    expect(poseAt(ticks, times, 0.25)!.x_m).toBe(2);
    expect(poseAt(ticks, times, 0.35)!.y_m).toBe(1);
    expect(poseAt([], [], 0)).toBeNull();
  });
  it('marks the cones hit by then in the attempt under way', async () => {
    const { timedEvents } = await import('../src/lib/trace');
    const ev = timedEvents(twoAttempts());
    expect([...hitsBy(ev, 0, 0.05)]).toEqual([]);
    expect([...hitsBy(ev, 0, 0.2)]).toEqual([4]);
    expect([...hitsBy(ev, 0.3, 0.4)]).toEqual([]);
    expect([...hitsBy(ev, 0.3, 0.5)]).toEqual([7]);
  });
  it('plays at 1×, 2× or 4×, stops at the end and starts over from there', () => {
    const c = new ReplayClock(10, 20);
    expect(c.advance(1)).toBe(false);
    c.play();
    c.advance(1);
    expect(c.t_s).toBe(11);
    c.rate = 4;
    c.advance(1);
    expect(c.t_s).toBe(15);
    c.advance(5);
    expect(c.t_s).toBe(20);
    expect(c.playing).toBe(false);
    c.play();
    expect(c.t_s).toBe(10);
    c.seek(99);
    expect(c.t_s).toBe(20);
  });
  it('unwraps the heading through ±180° within an attempt', () => {
    const cols = columns(twoAttempts());
    expect(cols.heading_deg.map((d) => Math.round(d * 10) / 10)).toEqual([0, 5.7, 11.5, 0, 5.7, 11.5]);
    // 3.1 rad = 177.6°; to −3.1 is +0.083 rad (4.8°) the short way; to −3.0 another 5.7°.
    expect(unwrappedDeg([3.1, -3.1, -3.0]).map((d) => Math.round(d))).toEqual([178, 182, 188]);
  });
});

describe('driver\'s-eye resolution', () => {
  it('steps down while frames are slow, and back up only after a hold', () => {
    const r = new RenderScale();
    let now = 0;
    const run = (n: number, dt: number) => {
      let changed = 0;
      for (let i = 0; i < n; i++) if (r.frame(dt, (now += dt))) changed++;
      return changed;
    };
    expect(r.scale).toBe(1);
    run(30, 40); // 25 fps
    expect(r.scale).toBe(RENDER_SCALES[1]);
    run(30, 40);
    expect(r.scale).toBe(RENDER_SCALES[2]);
    run(60, 40); // no lower scale
    expect(r.scale).toBe(RENDER_SCALES[2]);
    run(30, 16.7); // fast again, but within the hold
    expect(r.scale).toBe(RENDER_SCALES[2]);
    run(600, 16.7); // 10 s at 60 fps
    expect(r.scale).toBe(1);
    // A stall (hidden tab) is not a slow frame.
    expect(r.frame(5000, (now += 5000))).toBe(false);
  });
});

describe('review charts', () => {
  it('give the torque axis ± τ_max, also with guidance off (all zeros)', () => {
    const near = (got: [number, number], want: [number, number]) => {
      expect(got[0]).toBeCloseTo(want[0], 12);
      expect(got[1]).toBeCloseTo(want[1], 12);
    };
    near(torqueAxisRange([0, 0, 0], 3), [-3.15, 3.15]);
    near(torqueAxisRange([0.5, -4], 3), [-4.2, 4.2]);
    near(torqueAxisRange([], 0), [-1.05, 1.05]);
    near(torqueAxisRange([NaN], 2), [-2.1, 2.1]);
  });
  it('stack overlapping event labels in rows and leave out what does not fit', () => {
    // Apart: one row.
    expect(layoutLabels([{ x: 0, width: 50 }, { x: 100, width: 50 }], 3, 6)).toEqual([0, 0]);
    // A pile of five at one place: three rows, two left out; the next clear label goes back to the top row.
    const pile = Array.from({ length: 5 }, (_, i) => ({ x: 200 + i, width: 60 }));
    expect(layoutLabels([...pile, { x: 300, width: 40 }], 3, 6)).toEqual([0, 1, 2, null, null, 0]);
    // Touching within the gap counts as overlapping.
    expect(layoutLabels([{ x: 0, width: 50 }, { x: 53, width: 10 }], 3, 6)).toEqual([0, 1]);
  });
  it('find the markers under a cursor, nearest first', () => {
    expect(markersNear([10, 52, 50, 90], 51, 5)).toEqual([1, 2]);
    expect(markersNear([10, 90], 50)).toEqual([]);
  });
  it('show both pull directions in the wheel legend, in the colours the wheel draws them', () => {
    const entries = wheelLegendEntries();
    expect(entries).toContainEqual({ label: 'pull left', color: WHEEL_COLORS.pullLeft });
    expect(entries).toContainEqual({ label: 'pull right', color: WHEEL_COLORS.pullRight });
    expect(WHEEL_COLORS.pullLeft).not.toBe(WHEEL_COLORS.pullRight);
  });
  it('turn the speedometer needle over a 270° sweep', () => {
    expect(needleDeg(0)).toBe(-135);
    expect(needleDeg(70)).toBe(0);
    expect(needleDeg(500)).toBe(135);
    expect(needleDeg(NaN)).toBe(-135);
  });
});
