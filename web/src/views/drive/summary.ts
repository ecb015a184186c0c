//! The end-of-run dialog: score and the main numbers, with links to the
//! review and to another run.

import type { SummaryRecord } from '../../api/types';
import { h } from '../../lib/dom';
import { score } from '../../lib/score';
import { fmt, formatLapTime, kmhFromMps } from '../../lib/units';

export function rmsErrorDeg(s: SummaryRecord): number | null {
  const v = s.metrics['rms_error_vs_expert_deg'];
  return typeof v === 'number' && Number.isFinite(v) ? v : null;
}

export function scoreOf(s: SummaryRecord): number {
  return score({ completed: s.completed, cones_hit: s.cones_hit, off_road_ticks: s.off_road_ticks, rms_error_vs_expert_deg: rmsErrorDeg(s) });
}

export function summaryDialog(id: string, s: SummaryRecord): HTMLDialogElement {
  const row = (k: string, v: string) => h('tr', null, h('th', null, k), h('td', { class: 'num' }, v));
  const d = h('dialog', { class: 'summary', 'data-score': scoreOf(s) },
    h('h2', null, s.completed ? 'Course completed' : 'Run ended'),
    h('div', { class: 'score', 'aria-label': 'score' }, String(scoreOf(s)), h('small', { class: 'muted', style: 'font-size:1rem' }, ' / 100')),
    h('table', null, h('tbody', null,
      row('time', formatLapTime(s.duration_s)),
      row('cones hit', String(s.cones_hit)),
      row('off road, s', fmt(s.off_road_ticks / 30, 1)),
      row('RMS error vs expert, °', fmt(rmsErrorDeg(s), 1)),
      row('mean authority', fmt(s.metrics['mean_authority'], 2)),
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
