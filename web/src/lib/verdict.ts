//! Words for the server's judgement of a run: verdict, fail reasons,
//! assistance and score. Pure formatting of what the summary says: the
//! rules and the score are the server's (`session/verdict.rs`), never
//! computed here. A summary recorded before verdicts has none of these
//! fields: it reads "not judged" and "—".

import type { Assistance, FailKind, FailReason, SummaryRecord, Verdict } from '../api/types';
import { fmt } from './units';

/** Shown for a value a run recorded before verdicts does not have. */
export const MISSING = '—';

type Judged = Pick<SummaryRecord, 'verdict' | 'assistance' | 'score'>;

export function verdictOf(s: Judged | null | undefined): Verdict | null {
  return s?.verdict ?? null;
}

/** `pass`, `fail`, or `null` for a run without a verdict. */
export function verdictWord(s: Judged | null | undefined): 'pass' | 'fail' | null {
  const v = verdictOf(s);
  return v ? (v.passed ? 'pass' : 'fail') : null;
}

/** `PASS`, `FAIL` or `not judged`. */
export function verdictTitle(s: Judged | null | undefined): string {
  const w = verdictWord(s);
  return w ? w.toUpperCase() : 'not judged';
}

/** The server's score, or "—". */
export function scoreText(s: Judged | null | undefined): string {
  return s?.score == null ? MISSING : String(s.score);
}

/** Short names of the reason kinds. */
export const REASON_KINDS: Record<FailKind, string> = {
  cone_touched: 'cone touched',
  set_entered: 'cone-set area entered',
  off_road: 'off road',
  spin: 'spin',
  not_finished: 'not finished',
  finished_off_road: 'finished off the road',
};

/** When and where, in words: `at 12.3 s, x 45.2 m, y 1.0 m`. */
export function reasonPlace(r: Pick<FailReason, 'time_s' | 'x_m' | 'y_m'>): string {
  return `at ${fmt(r.time_s, 1)} s, x ${fmt(r.x_m, 1)} m, y ${fmt(r.y_m, 1)} m`;
}

/** One line per reason: its time, then the server's words (which say the place along the course). */
export function reasonLine(r: FailReason): string {
  return `${fmt(r.time_s, 1)} s — ${r.text}`;
}

/** The reasons in lines, with the ones the server left out counted. */
export function reasonLines(v: Verdict): string[] {
  const lines = v.reasons.map(reasonLine);
  const omitted = v.omitted ?? 0;
  if (omitted > 0) lines.push(`… and ${omitted} more reason${omitted === 1 ? '' : 's'}`);
  return lines;
}

/** A share in [0, 1] as a whole percentage: `72 %`. */
export function percent(v: number | null | undefined, digits = 0): string {
  return v == null || !Number.isFinite(v) ? MISSING : `${(v * 100).toFixed(digits)} %`;
}

/** Rows for the hands-off time and guidance's share of the steering work. */
export function assistanceRows(a: Assistance | null | undefined): Array<[string, string]> {
  return [
    ['hands off', a ? `${fmt(a.hands_off_s, 1)} s` : MISSING],
    ['guidance share of the steering work', a ? percent(a.guidance_work_share) : MISSING],
    ['assisted', a ? (a.assisted ? 'yes' : 'no') : MISSING],
  ];
}

/** In a list cell: `16.9 s hands off · 100 % guidance`, or "—" without a measure. */
export function assistanceBrief(a: Assistance | null | undefined): string {
  return a ? `${fmt(a.hands_off_s, 1)} s hands off · ${percent(a.guidance_work_share)} guidance` : MISSING;
}

export function isAssisted(s: Judged | null | undefined): boolean {
  return s?.assistance?.assisted === true;
}

/** RMS wheel-angle error against the expert, deg (a named metric). */
export function rmsErrorDeg(s: Pick<SummaryRecord, 'metrics'>): number | null {
  const v = s.metrics['rms_error_vs_expert_deg'];
  return typeof v === 'number' && Number.isFinite(v) ? v : null;
}
