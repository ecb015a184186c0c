import { describe, expect, it } from 'vitest';
import { RemoteLaw, type GuidanceStream } from '../src/lib/guidance-law';
import golden from './fixtures/guidance-golden.json';

/** The browser's law must put out the server's torque to this, N·m (remote.rs's module doc). */
const TOLERANCE_NM = 1e-9;

type Step = [number | null, number, number, number];
type Op = Step | { op: 'stream'; stream: GuidanceStream } | { op: 'stop' } | { op: 'resume' };

const num = (v: number | null): number => (v === null ? NaN : v);

/** Replays one golden case; returns the worst |Δτ| and how many steps it compared. */
function replay(ops: Op[]): { worst: number; steps: number; failures: string[] } {
  const law = new RemoteLaw();
  let worst = 0;
  let steps = 0;
  const failures: string[] = [];
  for (const op of ops) {
    if (Array.isArray(op)) {
      const [angle, rate, dt, torque] = op;
      const got = law.step(num(angle), rate, dt);
      const d = Math.abs(got - torque);
      if (!(d <= TOLERANCE_NM) && failures.length < 3) failures.push(`step ${steps}: got ${got}, server ${torque}`);
      worst = Math.max(worst, Number.isFinite(d) ? d : Infinity);
      steps++;
    } else if (op.op === 'stream') {
      law.receive(op.stream);
    } else if (op.op === 'stop') {
      law.stop();
    } else {
      law.resume();
    }
  }
  return { worst, steps, failures };
}

describe('the guidance law beside the wheel is the server’s (golden vectors)', () => {
  const doc = golden as unknown as { format: string; cases: { name: string; ops: Op[] }[] };
  it('reads the vectors it was written for', () => {
    expect(doc.format).toBe('drivecoach-guidance-golden/1');
    expect(doc.cases.length).toBeGreaterThanOrEqual(7);
  });
  let worstOverall = 0;
  for (const c of doc.cases) {
    it(`${c.name}: every step within ${TOLERANCE_NM} N·m`, () => {
      const r = replay(c.ops);
      worstOverall = Math.max(worstOverall, r.worst);
      expect(r.steps).toBeGreaterThan(100);
      expect(r.failures).toEqual([]);
      expect(r.worst).toBeLessThanOrEqual(TOLERANCE_NM);
    });
  }
  it('reports the worst difference', () => {
    console.log(`guidance-law: worst |Δτ| over all golden steps = ${worstOverall.toExponential(3)} N·m`);
    expect(worstOverall).toBeLessThanOrEqual(TOLERANCE_NM);
  });
});

describe('the law’s own safety', () => {
  const stream = (tick: number, target_rad: number): GuidanceStream => ({
    tick,
    target_rad,
    authority: 1,
    stiffness_nm_per_rad: 40,
    damping_nms_per_rad: 2.2,
    feedforward: 1,
    align_torque_nm: 0,
    torque_max_nm: 3,
    slew_nm_per_s: 60,
    bandwidth_radps: 20,
    stale_after_s: 0.05,
  });
  it('puts out zero with no stream, and ramps out when the stream stops', () => {
    const law = new RemoteLaw();
    expect(law.step(0, 0, 0.002)).toBe(0);
    for (let i = 0; i < 100; i++) {
      if (i % 16 === 0) law.receive(stream(i / 16, 1));
      law.step(0, 0, 0.002);
    }
    expect(Math.abs(law.lastNm())).toBeGreaterThan(1);
    // No stream since: stale after 50 ms, then at most 3/60 = 50 ms of ramp.
    let zeroAt = NaN;
    for (let s = 0; s < 0.2; s += 0.002) if (law.step(0, 0, 0.002) === 0 && Number.isNaN(zeroAt)) zeroAt = s;
    expect(zeroAt).toBeLessThan(0.1);
  });
  it('ignores an older tick, and a non-finite stream counts as none', () => {
    const law = new RemoteLaw();
    law.receive(stream(5, 1));
    law.receive(stream(4, -1));
    expect(law.current()?.target_rad).toBe(1);
    law.receive({ ...stream(6, NaN) });
    expect(law.current()).toBeNull();
  });
});
