//! Course geometry for drawing: the cone positions of a course, in the same
//! order as the server's `Course::cones()` so that the `cone` index of a
//! `cone_hit` event names the same cone here.

import type { ConeRow, ConeSet, Course } from '../api/types';

/** Courses as the server's schema defines them (generated types). */
export type CourseDef = Course;
export type ConeSetDef = ConeSet;
export type ConeRowDef = ConeRow;

export interface Cone {
  x_m: number;
  y_m: number;
  /** Index of the set the cone lines; null for a boundary cone. */
  set: number | null;
}

/** Default spacing and radius of the course file format. */
export const DEFAULT_CONE_SPACING_M = 2.5;
export const DEFAULT_CONE_RADIUS_M = 0.15;
/** Same slack as the server: 20 m / 2.5 m is 8 intervals, not 9. */
const SPACING_SLACK = 1e-9;

function intervals(len: number, spacing: number): number {
  if (!(len > 0)) return 0;
  return Math.max(1, Math.ceil((len / spacing) * (1 - SPACING_SLACK)));
}

function lerpStep(a: number, b: number, i: number, n: number): number {
  return i >= n ? b : a + (b - a) * (i / n);
}

/** Perimeter cones of a set: right edge, left edge, then the inner cones of entry and exit edges. */
export function setConePositions(s: ConeSetDef): Array<[number, number]> {
  const spacing = s.cone_spacing_m ?? DEFAULT_CONE_SPACING_M;
  const nx = intervals(s.x_end_m - s.x_start_m, spacing);
  const ny = intervals(s.y_max_m - s.y_min_m, spacing);
  const along = (y: number): Array<[number, number]> => {
    const out: Array<[number, number]> = [];
    for (let i = 0; i <= nx; i++) out.push([lerpStep(s.x_start_m, s.x_end_m, i, nx), y]);
    return out;
  };
  const out = along(s.y_min_m);
  if (ny > 0) out.push(...along(s.y_max_m));
  for (let j = 1; j < ny; j++) {
    const y = lerpStep(s.y_min_m, s.y_max_m, j, ny);
    out.push([s.x_start_m, y], [s.x_end_m, y]);
  }
  return out;
}

export function rowConePositions(r: ConeRowDef): Array<[number, number]> {
  const n = Math.max(0, r.count - 1);
  const out: Array<[number, number]> = [];
  for (let i = 0; i < r.count; i++) {
    out.push([lerpStep(r.x_start_m, r.x_end_m, i, n), lerpStep(r.y_start_m, r.y_end_m, i, n)]);
  }
  return out;
}

/** Every cone of the course, indexed like the server's hit events. */
export function courseCones(c: CourseDef): Cone[] {
  const cones: Cone[] = [];
  c.cone_sets.forEach((s, set) => {
    for (const [x_m, y_m] of setConePositions(s)) cones.push({ x_m, y_m, set });
  });
  for (const r of c.boundary_cones ?? []) {
    for (const [x_m, y_m] of rowConePositions(r)) cones.push({ x_m, y_m, set: null });
  }
  return cones;
}
