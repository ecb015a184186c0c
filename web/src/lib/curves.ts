//! Shapes a server learning-curve series (`GET /api/progress`) into chart
//! columns. The grouping, the run numbers and the best run are the
//! server's. This module only splits the points into the trainee's own
//! runs and assisted runs, which are drawn apart, and keeps a running pass
//! rate over the trainee's own judged runs.

import type { CurvePoint, Series } from '../api/types';

type Col = Array<number | null>;

export interface CurveColumns {
  /** Run numbers (`n`), the x axis. */
  n: number[];
  /** 1 passed, 0 failed, per unassisted run; null elsewhere. */
  passed: Col;
  /** The same for assisted runs. */
  passedAssisted: Col;
  /** Share passed of the unassisted judged runs so far; null at runs that do not count. */
  passRate: Col;
  cones: Col;
  conesAssisted: Col;
  rms: Col;
  rmsAssisted: Col;
  authority: Col;
  authorityAssisted: Col;
  /** `n` of the best unassisted run, if the server named one in this series. */
  bestN: number | null;
}

/** `slalom · guidance fixed · 30–45 km/h`. */
export function seriesTitle(s: Pick<Series, 'course' | 'guidance' | 'speed_band'>): string {
  return `${s.course} · guidance ${s.guidance} · ${s.speed_band} km/h`;
}

/** A stable key for a series (for element ids and tests). */
export function seriesKey(s: Pick<Series, 'course' | 'guidance' | 'speed_band'>): string {
  return `${s.course}|${s.guidance}|${s.speed_band}`;
}

const passValue = (p: CurvePoint): number | null => (p.passed == null ? null : p.passed ? 1 : 0);

export function curveColumns(s: Series): CurveColumns {
  const own = (p: CurvePoint, v: number | null) => (p.assisted ? null : v);
  const helped = (p: CurvePoint, v: number | null) => (p.assisted ? v : null);
  let judged = 0;
  let passes = 0;
  const passRate: Col = s.points.map((p) => {
    if (p.assisted || p.passed == null) return null;
    judged += 1;
    if (p.passed) passes += 1;
    return passes / judged;
  });
  const best = s.best_session_id == null ? undefined : s.points.find((p) => p.session_id === s.best_session_id);
  return {
    n: s.points.map((p) => p.n),
    passed: s.points.map((p) => own(p, passValue(p))),
    passedAssisted: s.points.map((p) => helped(p, passValue(p))),
    passRate,
    cones: s.points.map((p) => own(p, p.cones_hit)),
    conesAssisted: s.points.map((p) => helped(p, p.cones_hit)),
    rms: s.points.map((p) => own(p, p.rms_error_deg ?? null)),
    rmsAssisted: s.points.map((p) => helped(p, p.rms_error_deg ?? null)),
    authority: s.points.map((p) => own(p, p.mean_authority)),
    authorityAssisted: s.points.map((p) => helped(p, p.mean_authority)),
    bestN: best ? best.n : null,
  };
}
