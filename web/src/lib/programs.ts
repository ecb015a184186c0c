//! Words for training programs: a step's speed and guidance, the trainee's
//! next step, test scores and a group's means with their 95 % intervals.
//! Which step is next and every statistic come from the server; this only
//! formats them.

import type { GuidanceSpec, Estimate, NextStep, Program, SpeedSpec, StepKind, TestScores } from '../api/types';
import { fmt } from './units';
import { MISSING, percent } from './verdict';

export const STEP_KINDS: Record<StepKind, string> = {
  baseline: 'baseline',
  training: 'training',
  post_test: 'post-test',
  retention: 'retention',
};

/** `40 km/h`, `random speed profile`, … */
export function speedLabel(s: SpeedSpec | null | undefined): string {
  switch (s?.kind) {
    case 'constant':
      return `${fmt(s.kmh, 0)} km/h`;
    case 'random':
      return 'random speed profile';
    case 'profile':
      return 'speed profile';
    case 'pedals':
      return 'pedals';
    default:
      return 'default speed';
  }
}

/** `guidance off`, `fixed guidance`, `fixed guidance (authority 0.5)`, `fading guidance`. */
export function guidanceLabel(g: GuidanceSpec | null | undefined): string {
  const mode = g?.mode ?? 'fixed';
  if (mode === 'off') return 'guidance off';
  if (mode === 'fixed' && g?.authority != null && g.authority !== 1) return `fixed guidance (authority ${fmt(g.authority, 2)})`;
  return `${mode} guidance`;
}

/** `baseline 1, run 1 of 2: slalom, 40 km/h, guidance off` (runs counted from 1). */
export function stepText(n: NextStep): string {
  return `${n.label}, run ${n.run + 1} of ${n.runs}: ${n.course}, ${speedLabel(n.speed)}, ${guidanceLabel(n.guidance)}`;
}

/** `Program Slalom basics — baseline 1, run 1 of 2: slalom, 40 km/h, guidance off`. */
export function nextStepText(programName: string, n: NextStep | null | undefined): string {
  return n ? `Program ${programName} — ${stepText(n)}` : `Program ${programName} — complete`;
}

/** When a retention test opens, if it is not open at `now`. */
export function opensAt(n: NextStep, now: Date = new Date()): Date | null {
  if (!n.available_at) return null;
  const t = new Date(n.available_at);
  return Number.isNaN(t.getTime()) || t.getTime() <= now.getTime() ? null : t;
}

/** A test's scores: `pass 50 % · 2.5 cones · RMS 3.1°`. */
export function testText(t: TestScores | null | undefined): string {
  if (!t) return MISSING;
  return `pass ${percent(t.pass_rate)} · ${fmt(t.cones_hit, 1)} cones · RMS ${t.rms_error_deg == null ? MISSING : `${fmt(t.rms_error_deg, 1)}°`}`;
}

/** `0.50 [0.12, 0.88]`, scaled (`scale` 100 with `unit` " %" for rates). */
export function meanCiText(m: Estimate | null | undefined, digits = 1, scale = 1, unit = ''): string {
  if (!m) return MISSING;
  const v = (x: number) => `${fmt(x * scale, digits)}${unit}`;
  return m.n > 1 ? `${v(m.mean)} [${v(m.lo)}, ${v(m.hi)}]` : `${v(m.mean)} (one trainee: no interval)`;
}

/** Total runs in a program. */
export function runCount(p: Program): number {
  return p.steps.reduce((a, s) => a + s.runs, 0);
}

/**
 * The document the editor starts from: a short program (a baseline run,
 * two training runs with fixed guidance, a post-test, retention a day
 * later) on the ISO 3888-2 lane change at a constant 60 km/h, quick to
 * drive. The server checks it like any other document.
 */
export const STARTER_PROGRAM: Program = {
  name: 'Lane change basics',
  description: 'A baseline run on the ISO 3888-2 lane change, two runs with full guidance, a post-test, and a retention test a day later; all at a constant 60 km/h.',
  steps: [
    { kind: 'baseline', runs: 1, courses: ['iso3888-2'], speed: { kind: 'constant', kmh: 60 } },
    { kind: 'training', runs: 2, courses: ['iso3888-2'], speed: { kind: 'constant', kmh: 60 }, guidance: { mode: 'fixed' } },
    { kind: 'post_test', runs: 1, courses: ['iso3888-2'], speed: { kind: 'constant', kmh: 60 } },
    { kind: 'retention', runs: 1, courses: ['iso3888-2'], speed: { kind: 'constant', kmh: 60 }, gap_hours: 24 },
  ],
};

/** JSON on one line, with a space after each `,` and `:` between values. */
function compactJson(v: unknown): string {
  if (Array.isArray(v)) return `[${v.map(compactJson).join(', ')}]`;
  if (v !== null && typeof v === 'object') {
    const entries = Object.entries(v).filter(([, x]) => x !== undefined);
    return `{${entries.map(([k, x]) => `${JSON.stringify(k)}: ${compactJson(x)}`).join(', ')}}`;
  }
  return JSON.stringify(v);
}

/** A program document for the editor: one line per step, as `courses/programs/default.json` is written. */
export function programJson(p: Program): string {
  const top = Object.entries(p).filter(([k, v]) => k !== 'steps' && v !== undefined).map(([k, v]) => `  ${JSON.stringify(k)}: ${JSON.stringify(v)}`);
  const steps = p.steps.map((s) => `    ${compactJson(s)}`);
  return `{\n${[...top, `  "steps": [\n${steps.join(',\n')}\n  ]`].join(',\n')}\n}`;
}
