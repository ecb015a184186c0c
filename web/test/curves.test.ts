import { describe, expect, it } from 'vitest';
import type { CurvePoint, Series } from '../src/api/types';
import { curveColumns, seriesKey, seriesTitle } from '../src/lib/curves';

const pt = (n: number, passed: boolean | null, assisted: boolean, cones: number, score: number | null): CurvePoint => ({
  n, session_id: `s${n}`, created_at: `2026-12-16T10:0${n}:00Z`, passed, assisted, cones_hit: cones,
  rms_error_deg: cones + 0.5, mean_authority: assisted ? 1 : 0, score,
});

const series: Series = {
  course: 'iso3888-2', guidance: 'fixed', speed_band: '45–60',
  // fail, pass, assisted pass (does not count), not judged (does not count), pass
  points: [pt(1, false, false, 2, 20), pt(2, true, false, 0, 80), pt(3, true, true, 0, 97), pt(4, null, false, 1, null), pt(5, true, false, 0, 75)],
  best_session_id: 's2',
};

describe('learning-curve columns', () => {
  it('names the series by course, guidance and speed band', () => {
    expect(seriesTitle(series)).toBe('iso3888-2 · guidance fixed · 45–60 km/h');
    expect(seriesKey(series)).toBe('iso3888-2|fixed|45–60');
  });
  it('splits own and assisted runs', () => {
    const c = curveColumns(series);
    expect(c.n).toEqual([1, 2, 3, 4, 5]);
    expect(c.passed).toEqual([0, 1, null, null, 1]);
    expect(c.passedAssisted).toEqual([null, null, 1, null, null]);
    expect(c.cones).toEqual([2, 0, null, 1, 0]);
    expect(c.conesAssisted).toEqual([null, null, 0, null, null]);
    expect(c.rmsAssisted).toEqual([null, null, 0.5, null, null]);
    expect(c.authority).toEqual([0, 0, null, 0, 0]);
    expect(c.authorityAssisted).toEqual([null, null, 1, null, null]);
  });
  it('keeps a running pass rate over own judged runs only', () => {
    // 0/1, 1/2, (assisted), (not judged), 2/3
    expect(curveColumns(series).passRate).toEqual([0, 0.5, null, null, 2 / 3]);
  });
  it('marks the server\'s best run, and none when it named none', () => {
    expect(curveColumns(series).bestN).toBe(2);
    expect(curveColumns({ ...series, best_session_id: null }).bestN).toBeNull();
    expect(curveColumns({ ...series, best_session_id: 'gone' }).bestN).toBeNull();
  });
});
