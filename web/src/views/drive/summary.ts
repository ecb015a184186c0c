//! The end-of-run dialog: the server's verdict (pass or fail, and why, each
//! reason with its time and place), whether guidance did the driving
//! (assisted), the server's score and the main numbers, with links to the
//! review and to another run.

import type { SummaryRecord } from '../../api/types';
import { h } from '../../lib/dom';
import { fmt, formatLapTime, kmhFromMps } from '../../lib/units';
import { assistanceRows, isAssisted, reasonLines, rmsErrorDeg, scoreText, verdictOf, verdictTitle, verdictWord } from '../../lib/verdict';

/** The verdict as a heading-sized badge, plus "assisted" when guidance drove. */
export function verdictBadges(s: SummaryRecord): HTMLElement {
  const w = verdictWord(s);
  return h('div', { class: 'verdict-line' },
    h('span', { class: `verdict ${w ?? 'none'}`, 'data-verdict': w ?? 'none' }, verdictTitle(s)),
    isAssisted(s) ? h('span', { class: 'badge assisted', title: 'guidance did much of the driving: never counted as a best' }, 'assisted') : null,
  );
}

/** The fail reasons as a list (nothing for a pass or a run without a verdict). */
export function reasonList(s: SummaryRecord): HTMLElement | null {
  const v = verdictOf(s);
  if (!v || v.passed) return null;
  return h('ul', { class: 'reasons' }, ...reasonLines(v).map((l, i) => h('li', { 'data-kind': v.reasons[i]?.kind ?? 'omitted' }, l)));
}

export function summaryDialog(id: string, s: SummaryRecord): HTMLDialogElement {
  const row = (k: string, v: string) => h('tr', null, h('th', null, k), h('td', { class: 'num' }, v));
  const v = verdictOf(s);
  const d = h('dialog', { class: 'summary', 'data-score': s.score ?? null, 'data-verdict': verdictWord(s) ?? 'none', 'data-assisted': String(isAssisted(s)) },
    h('h2', null, v?.completed ? 'Course completed' : 'Run ended'),
    verdictBadges(s),
    reasonList(s),
    h('div', { class: 'score', 'aria-label': 'score' }, scoreText(s), h('small', { class: 'muted', style: 'font-size:1rem' }, s.score == null ? ' not scored' : ' / 100')),
    h('table', null, h('tbody', null,
      row('time', formatLapTime(s.duration_s)),
      row('cones hit', String(s.cones_hit)),
      row('off road, s', fmt(s.off_road_ticks / 30, 1)),
      row('RMS error vs expert, °', fmt(rmsErrorDeg(s), 1)),
      row('mean authority', fmt(s.metrics['mean_authority'], 2)),
      ...assistanceRows(s.assistance).slice(0, 2).map(([k, val]) => row(k, val)),
      row('speed, km/h', `${fmt(kmhFromMps(s.speed_min_mps), 0)}–${fmt(kmhFromMps(s.speed_max_mps), 0)}`),
    )),
    h('p', { class: 'controls' },
      h('a', { href: `#/sessions/${id}`, class: 'review-link', onclick: () => d.close() }, 'Open the review'),
      h('a', { href: '#/drive', onclick: () => d.close() }, 'Drive again'),
      h('button', { type: 'button', onclick: () => d.close() }, 'Close'),
    ),
  );
  queueMicrotask(() => d.showModal());
  d.addEventListener('close', () => d.remove());
  return d;
}
