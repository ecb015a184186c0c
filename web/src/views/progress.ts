//! A trainee's progress across sessions: cone hits, RMS error against the
//! expert and mean guidance authority, session by session.

import uPlot from 'uplot';
import { errorText } from '../api/client';
import { listSessions } from '../api/sessions';
import type { SessionInfo } from '../api/types';
import { currentUser, isInstructor } from '../app';
import { h, errorBox, formatDateTime } from '../lib/dom';
import { fmt } from '../lib/units';
import { go, type Cleanup } from '../router';
import { rmsErrorDeg, scoreOf } from './drive/summary';

export interface ProgressPoint {
  n: number;
  session: SessionInfo;
  cones_hit: number;
  rms_error_deg: number | null;
  mean_authority: number | null;
  score: number;
}

/** Finished sessions with a summary, oldest first, numbered from 1. */
export function progressPoints(sessions: readonly SessionInfo[]): ProgressPoint[] {
  return sessions
    .filter((s) => s.summary != null && !s.live)
    .slice()
    .sort((a, b) => a.created_at.localeCompare(b.created_at))
    .map((s, i) => {
      const sum = s.summary!;
      const a = sum.metrics['mean_authority'];
      return { n: i + 1, session: s, cones_hit: sum.cones_hit, rms_error_deg: rmsErrorDeg(sum), mean_authority: typeof a === 'number' ? a : null, score: scoreOf(sum) };
    });
}

export async function progressPage(root: HTMLElement, params: Record<string, string>): Promise<Cleanup | void> {
  const me = currentUser();
  const trainee = params.trainee ?? (isInstructor() ? '' : me?.name ?? '');
  root.append(h('h1', null, trainee ? `Progress: ${trainee}` : 'Progress'));
  let all: SessionInfo[];
  try {
    all = await listSessions(trainee ? { trainee } : {});
  } catch (e) {
    root.append(errorBox(`Could not load the sessions: ${errorText(e)}`));
    return;
  }
  if (isInstructor()) {
    const names = [...new Set((trainee ? (await listSessions({}).catch(() => all)) : all).map((s) => s.trainee))].sort();
    const pick = h('select', { name: 'trainee', onchange: (e: Event) => go(`/progress/${encodeURIComponent((e.target as HTMLSelectElement).value)}`) },
      h('option', { value: '' }, 'choose a trainee'), ...names.map((n) => h('option', { value: n, selected: n === trainee }, n)));
    root.append(h('p', null, h('label', null, 'Trainee', pick)));
    if (!trainee) return;
  }
  const pts = progressPoints(all.filter((s) => s.trainee === trainee));
  if (pts.length === 0) {
    root.append(h('p', { class: 'muted' }, 'No finished sessions yet.'));
    return;
  }
  const plotEl = h('div', { class: 'plot progress' }, h('h3', null, 'Across sessions'));
  root.append(plotEl);
  const width = () => Math.max(300, plotEl.clientWidth - 16);
  const axis = { stroke: '#8b96a3', grid: { stroke: '#2c343f' } };
  const plot = new uPlot(
    {
      width: width(),
      height: 280,
      scales: { x: { time: false, range: [0.5, pts.length + 0.5] }, y: { range: (_u, _min, max) => [0, Math.max(5, max * 1.1)] }, a: { range: [0, 1.05] } },
      axes: [{ ...axis, label: 'session', incrs: [1, 2, 5, 10, 20, 50, 100] }, { ...axis, label: 'cones hit · RMS error, °' }, { ...axis, label: 'authority', scale: 'a', side: 1, grid: { show: false } }],
      series: [
        { label: 'session' },
        { label: 'cones hit', stroke: '#f85149', width: 2, points: { show: true } },
        { label: 'RMS error vs expert, °', stroke: '#58a6ff', width: 2, points: { show: true } },
        { label: 'mean authority', stroke: '#d2a8ff', width: 2, scale: 'a', points: { show: true } },
      ],
    },
    [pts.map((p) => p.n), pts.map((p) => p.cones_hit), pts.map((p) => p.rms_error_deg), pts.map((p) => p.mean_authority)],
    plotEl,
  );
  plotEl.dataset.points = String(pts.length);
  const ro = new ResizeObserver(() => plot.setSize({ width: width(), height: 280 }));
  ro.observe(plotEl);
  root.append(
    h('table', { class: 'progress-table', style: 'margin-top:1rem' },
      h('thead', null, h('tr', null, ...['#', 'started', 'mode', 'cones', 'RMS err °', 'authority', 'score', ''].map((t) => h('th', null, t)))),
      h('tbody', null, ...pts.map((p) => h('tr', null,
        h('td', null, String(p.n)), h('td', null, formatDateTime(p.session.created_at)), h('td', null, p.session.mode),
        h('td', { class: 'num' }, String(p.cones_hit)), h('td', { class: 'num' }, fmt(p.rms_error_deg, 1)), h('td', { class: 'num' }, fmt(p.mean_authority, 2)),
        h('td', { class: 'num' }, String(p.score)), h('td', null, h('a', { href: `#/sessions/${p.session.id}` }, 'review')))))),
  );
  return () => {
    ro.disconnect();
    plot.destroy();
  };
}
