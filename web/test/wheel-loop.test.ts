import { describe, expect, it } from 'vitest';
import { angleFromAxis, axisFromAngle, RateFilter, RATE_FILTER_TAU_S, sanitizeRange } from '../src/wheel/axis';
import { LatestSender, SafetyLimiter } from '../src/wheel/safety';
import { radFromDeg } from '../src/lib/units';

describe('axis → rim angle (HID X grows to the right; drivecoach angles are positive left)', () => {
  it('maps centre and full lock each side of a 16-bit axis at 900°', () => {
    expect(angleFromAxis(32767.5, 0, 65535, 900)).toBeCloseTo(0, 12);
    expect(angleFromAxis(0, 0, 65535, 900)).toBeCloseTo(radFromDeg(450), 12);
    expect(angleFromAxis(65535, 0, 65535, 900)).toBeCloseTo(-radFromDeg(450), 12);
    expect(angleFromAxis(16383.75, 0, 65535, 900)).toBeCloseTo(radFromDeg(225), 12);
  });
  it('maps the same axis over 270°, and a signed axis', () => {
    expect(angleFromAxis(0, 0, 65535, 270)).toBeCloseTo(radFromDeg(135), 12);
    expect(angleFromAxis(65535, 0, 65535, 270)).toBeCloseTo(-radFromDeg(135), 12);
    expect(angleFromAxis(0, -32767, 32767, 270)).toBe(-0);
    expect(angleFromAxis(-32767, -32767, 32767, 270)).toBeCloseTo(radFromDeg(135), 12);
    expect(angleFromAxis(32767, -32767, 32767, 900)).toBeCloseTo(-radFromDeg(450), 12);
  });
  it('inverts, clamps, and refuses nonsense', () => {
    const raw = axisFromAngle(radFromDeg(90), 0, 65535, 900);
    expect(Math.round(raw)).toBe(26214);
    expect(angleFromAxis(Math.round(raw), 0, 65535, 900)).toBeCloseTo(radFromDeg(90), 3);
    expect(angleFromAxis(-100, 0, 1023, 900)).toBeCloseTo(radFromDeg(450), 12);
    expect(angleFromAxis(NaN, 0, 1023, 900)).toBeNaN();
    expect(angleFromAxis(5, 7, 7, 900)).toBeNaN();
    expect([sanitizeRange(NaN), sanitizeRange(5), sanitizeRange(540.4), sanitizeRange(5000)]).toEqual([900, 40, 540, 1080]);
  });
});

describe('rate from filtered differences', () => {
  it('starts at rest, converges to a steady rate, and restarts after a gap', () => {
    const f = new RateFilter();
    expect(f.sample(0, 0)).toEqual({ rate_radps: 0, dt_s: 0 });
    let last = { rate_radps: 0, dt_s: 0 };
    for (let i = 1; i <= 200; i++) last = f.sample(2 * i * 0.002, i * 0.002);
    expect(last.dt_s).toBeCloseTo(0.002, 12);
    expect(last.rate_radps).toBeCloseTo(2, 6);
    // One step of the filter: α = dt/(τ+dt).
    const g = new RateFilter();
    g.sample(0, 0);
    expect(g.sample(0.01, 0.001).rate_radps).toBeCloseTo((0.001 / (RATE_FILTER_TAU_S + 0.001)) * 10, 12);
    expect(f.sample(1, 10).rate_radps).toBe(0);
  });
  it('does not move on a repeated time, and returns NaN for a non-finite angle', () => {
    const f = new RateFilter();
    f.sample(0, 1);
    f.sample(0.01, 1.001);
    const r = f.sample(5, 1.001);
    expect(r.dt_s).toBe(0);
    expect(f.sample(NaN, 1.002).rate_radps).toBeNaN();
  });
});

describe('the safety layer, applied last', () => {
  const dt = 0.002;
  it('ramps a non-finite torque to zero at the slew rate', () => {
    const s = new SafetyLimiter(2.2);
    for (let i = 0; i < 100; i++) s.apply({ torque_nm: 2, stream_max_nm: 3, slew_nm_per_s: 60, dt_s: dt });
    expect(s.lastNm()).toBeCloseTo(2, 12);
    const outs: number[] = [];
    for (let i = 0; i < 30; i++) outs.push(s.apply({ torque_nm: NaN, stream_max_nm: 3, slew_nm_per_s: 60, dt_s: dt }));
    expect(outs.every(Number.isFinite)).toBe(true);
    expect(outs[0]).toBeCloseTo(2 - 60 * dt, 12);
    // 2 N·m at 60 N·m/s: zero after 2/0.12 → 17 steps (34 ms), and stays there.
    expect(outs.findIndex((v) => v === 0)).toBe(16);
    expect(outs.slice(16).every((v) => v === 0)).toBe(true);
  });
  it('ramps out from the device’s own torque when the stream is stale', () => {
    const s = new SafetyLimiter(2);
    for (let i = 0; i < 100; i++) s.apply({ torque_nm: 3, stream_max_nm: 3, slew_nm_per_s: 60, dt_s: dt });
    expect(s.lastNm()).toBe(2);
    let steps = 0;
    while (s.apply({ torque_nm: 3, stream_max_nm: 3, slew_nm_per_s: 60, dt_s: dt, release: true }) !== 0) steps++;
    // 2 N·m at 60 N·m/s: 33 ms, whatever the law still asks.
    expect((steps + 1) * dt).toBeCloseTo(0.034, 6);
  });
  it('clamps to the device limit and to the stream’s τ_max, whichever is smaller', () => {
    const s = new SafetyLimiter(2.2);
    let out = 0;
    for (let i = 0; i < 100; i++) out = s.apply({ torque_nm: 5, stream_max_nm: 3, slew_nm_per_s: 60, dt_s: dt });
    expect(out).toBe(2.2);
    expect(s.lastForce()).toBe(1);
    for (let i = 0; i < 100; i++) out = s.apply({ torque_nm: -5, stream_max_nm: 1.5, slew_nm_per_s: 60, dt_s: dt });
    expect(out).toBe(-1.5);
    expect(s.lastForce()).toBeCloseTo(-1.5 / 2.2, 12);
  });
  it('limits every change to slew·dt, with dt capped after a gap', () => {
    const s = new SafetyLimiter(3);
    expect(s.apply({ torque_nm: 3, stream_max_nm: 3, slew_nm_per_s: 60, dt_s: dt })).toBeCloseTo(0.12, 12);
    expect(s.apply({ torque_nm: 3, stream_max_nm: 3, slew_nm_per_s: 60, dt_s: 1 })).toBeCloseTo(0.12 + 60 * 0.02, 12);
    expect(s.apply({ torque_nm: 3, stream_max_nm: 3, slew_nm_per_s: NaN, dt_s: dt })).toBeCloseTo(0.12 + 1.2 + 0.12, 12);
    s.zero();
    expect(s.lastNm()).toBe(0);
    expect(new SafetyLimiter(0).apply({ torque_nm: 1, stream_max_nm: 3, slew_nm_per_s: 60, dt_s: dt })).toBe(0);
  });
});

describe('one report in flight, always the newest value', () => {
  it('replaces a waiting value, skips repeats, and always sends a forced stop', async () => {
    const sent: number[] = [];
    const pending: Array<() => void> = [];
    const s = new LatestSender<number>(
      (v) => {
        sent.push(v);
        return new Promise<void>((r) => pending.push(r));
      },
      (a, b) => a === b,
      () => undefined,
    );
    s.offer(1);
    s.offer(2);
    s.offer(3);
    expect(sent).toEqual([1]);
    expect(s.dropped).toBe(1);
    pending.shift()?.();
    await Promise.resolve();
    await Promise.resolve();
    expect(sent).toEqual([1, 3]);
    pending.shift()?.();
    await Promise.resolve();
    await Promise.resolve();
    s.offer(3);
    expect(sent).toEqual([1, 3]);
    s.force(3);
    expect(sent).toEqual([1, 3, 3]);
  });
});
