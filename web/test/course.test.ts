import { readFileSync } from 'node:fs';
import { describe, expect, it } from 'vitest';
import { courseCones, setConePositions, type CourseDef } from '../src/lib/course';

const slalom = JSON.parse(readFileSync(new URL('../../courses/slalom.json', import.meta.url), 'utf8')) as CourseDef;

describe('cone positions (same order as the server)', () => {
  it('lines a 20 m × 3.5 m set with 2.5 m spacing: 8 + 2 intervals → 20 cones, corners once', () => {
    const s = slalom.cone_sets[0]!;
    const p = setConePositions(s);
    expect(p).toHaveLength(20);
    expect(p[0]).toEqual([60, -1.75]);
    expect(p[8]).toEqual([80, -1.75]);
    expect(p[9]).toEqual([60, 1.75]);
    expect(p[17]).toEqual([80, 1.75]);
    expect(p[18]).toEqual([60, 0]);
    expect(p[19]).toEqual([80, 0]);
    expect(new Set(p.map((q) => q.join())).size).toBe(20);
  });
  it('numbers the cones set by set', () => {
    const cones = courseCones(slalom);
    expect(cones).toHaveLength(60);
    expect(cones[20]!.set).toBe(1);
    expect(cones[20]!.x_m).toBe(135);
  });
  it('draws a single row when the set has no width', () => {
    expect(setConePositions({ name: 'r', x_start_m: 0, x_end_m: 5, y_min_m: 1, y_max_m: 1, pass: 'left' })).toEqual([[0, 1], [2.5, 1], [5, 1]]);
  });
});
