//! A trainee's progress in context (`GET /api/progress`): one learning
//! curve per course, guidance mode and speed band, as the server groups
//! them, with the pass rate, cone hits, RMS error against the expert and
//! mean guidance authority run by run. Assisted runs (guidance did the
//! driving) are drawn apart, with hollow markers, and listed as assisted;
//! the server's best run (never an assisted one) is highlighted.

import uPlot from 'uplot';
import { errorText } from '../api/client';
import { getProgress } from '../api/progress';
import { listSessions } from '../api/sessions';
import type { ProgressView, Series } from '../api/types';
import { currentUser, isInstructor } from '../app';
import { curveColumns, seriesKey, seriesTitle, type CurveColumns } from '../lib/curves';
import { h, errorBox, formatDateTime } from '../lib/dom';
import { fmt } from '../lib/units';
import { MISSING } from '../lib/verdict';
import { go, type Cleanup } from '../router';

const AXIS = { stroke: '#8b96a3', grid: { stroke: '#2c343f' } };
const C = { pass: '#3fb950', cones: '#f85149', rms: '#58a6ff', authority: '#d2a8ff', best: 'rgba(63,185,80,0.16)', bg: '#171b21' };
const HEIGHT = 260;
/** Half the width of the band behind the best run, CSS px (a fixed width, however many runs). */
const BEST_BAND_HALF_PX = 14;

/** A line through the trainee's own runs, with filled markers. */
const own = (label: string, stroke: string, scale: string, extra: Partial<uPlot.Series> = {}): uPlot.Series => ({
  label, stroke, scale, width: 2, spanGaps: true, points: { show: true, size: 7, fill: stroke, stroke }, ...extra,
});
/** Assisted runs: markers only, hollow, no line. */
const helped = (label: string, stroke: string, scale: string, size = 10): uPlot.Series => ({
  label, stroke, scale, width: 2, paths: () => null, points: { show: true, size, width: 2, fill: C.bg, stroke },
});

/** A green band behind the best run. */
function bestBand(bestN: number | null): uPlot.Plugin {
  return {
    hooks: {
      drawAxes: (u: uPlot) => {
        if (bestN == null) return;
        const c = u.ctx;
        const half = BEST_BAND_HALF_PX * devicePixelRatio;
        const x = u.valToPos(bestN, 'x', true);
        const x0 = x - half;
        c.save();
        c.fillStyle = C.best;
        c.fillRect(x0, u.bbox.top, 2 * half, u.bbox.height);
        c.fillStyle = C.pass;
        c.font = `${11 * devicePixelRatio}px system-ui, sans-serif`;
        c.fillText('best', x0 + 2 * devicePixelRatio, u.bbox.top + 12 * devicePixelRatio);
        c.restore();
      },
    },
  };
}

function curveChart(el: HTMLElement, cols: CurveColumns): { dispose: () => void } {
  const width = () => Math.max(300, el.clientWidth - 16);
  const last = cols.n[cols.n.length - 1] ?? 1;
  const plot = new uPlot(
    {
      width: width(),
      height: HEIGHT,
      scales: { x: { time: false, range: [0.5, last + 0.5] }, y: { range: (_u, _min, max) => [0, Math.max(5, (max ?? 0) * 1.1)] }, r: { range: [0, 1.05] } },
      axes: [
        { ...AXIS, label: 'run', incrs: [1, 2, 5, 10, 20, 50, 100] },
        { ...AXIS, label: 'cones hit · RMS error, °' },
        { ...AXIS, label: 'pass rate · authority', scale: 'r', side: 1, grid: { show: false } },
      ],
      series: [
        { label: 'run' },
        own('pass rate (own runs)', C.pass, 'r'),
        // Pass/fail markers larger than the others, so a run at 1 or 0 on both shows both.
        own('passed 1 / failed 0', C.pass, 'r', { width: 0, paths: () => null, points: { show: true, size: 11, fill: C.pass, stroke: C.pass } }),
        own('cones hit', C.cones, 'y'),
        own('RMS error vs expert, °', C.rms, 'y'),
        own('mean authority', C.authority, 'r', { dash: [5, 4] }),
        helped('assisted: passed 1 / failed 0', C.pass, 'r', 15),
        helped('assisted: cones hit', C.cones, 'y'),
        helped('assisted: RMS error, °', C.rms, 'y'),
        helped('assisted: authority', C.authority, 'r'),
      ],
      plugins: [bestBand(cols.bestN)],
    },
    [cols.n, cols.passRate, cols.passed, cols.cones, cols.rms, cols.authority, cols.passedAssisted, cols.conesAssisted, cols.rmsAssisted, cols.authorityAssisted],
    el,
  );
  const ro = new ResizeObserver(() => plot.setSize({ width: width(), height: HEIGHT }));
  ro.observe(el);
  return { dispose: () => { ro.disconnect(); plot.destroy(); } };
}

function seriesTable(s: Series): HTMLTableElement {
  const verdict = (p: Series['points'][number]) => (p.passed == null ? MISSING : h('span', { class: `verdict small ${p.passed ? 'pass' : 'fail'}` }, p.passed ? 'pass' : 'fail'));
  return h('table', { class: 'progress-table' },
    h('thead', null, h('tr', null, ...['#', 'started', 'course', 'guidance', 'verdict', 'assisted', 'cones', 'RMS err °', 'authority', 'score', ''].map((t, i) => h('th', { class: i >= 6 && i <= 9 ? 'num' : null }, t)))),
    h('tbody', null, ...s.points.map((p) => {
      const best = p.session_id === s.best_session_id;
      return h('tr', { 'data-session': p.session_id, class: [p.assisted ? 'assisted' : '', best ? 'best' : ''].join(' ').trim() || null },
        h('td', null, String(p.n)),
        h('td', null, formatDateTime(p.created_at)),
        h('td', null, s.course),
        h('td', null, s.guidance),
        h('td', null, verdict(p)),
        h('td', null, p.assisted ? h('span', { class: 'badge assisted' }, 'assisted') : 'no'),
        h('td', { class: 'num' }, String(p.cones_hit)),
        h('td', { class: 'num' }, fmt(p.rms_error_deg, 1)),
        h('td', { class: 'num' }, fmt(p.mean_authority, 2)),
        h('td', { class: 'num' }, p.score == null ? MISSING : String(p.score)),
        h('td', null, best ? h('span', { class: 'badge ok best' }, 'best') : null, ' ', h('a', { href: `#/sessions/${p.session_id}` }, 'review')),
      );
    })),
  );
}

async function traineeNames(): Promise<string[]> {
  const all = await listSessions({});
  return [...new Set(all.map((s) => s.trainee))].sort();
}

export async function progressPage(root: HTMLElement, params: Record<string, string>): Promise<Cleanup | void> {
  const me = currentUser();
  const trainee = params.trainee ?? (isInstructor() ? '' : me?.name ?? '');
  root.append(h('h1', null, trainee ? `Progress: ${trainee}` : 'Progress'));
  if (isInstructor()) {
    let names: string[] = [];
    try {
      names = await traineeNames();
    } catch (e) {
      root.append(errorBox(`Could not load the trainees: ${errorText(e)}`));
    }
    if (trainee && !names.includes(trainee)) names.push(trainee);
    const pick = h('select', { name: 'trainee', onchange: (e: Event) => go(`/progress/${encodeURIComponent((e.target as HTMLSelectElement).value)}`) },
      h('option', { value: '' }, 'choose a trainee'), ...names.map((n) => h('option', { value: n, selected: n === trainee }, n)));
    root.append(h('p', null, h('label', null, 'Trainee', pick)));
    if (!trainee) return;
  }
  let view: ProgressView;
  try {
    view = await getProgress(trainee);
  } catch (e) {
    root.append(errorBox(`Could not load the progress of ${trainee}: ${errorText(e)}`));
    return;
  }
  const series = view.series.filter((s) => s.points.length > 0);
  if (series.length === 0) {
    root.append(h('p', { class: 'muted' }, 'No finished sessions yet.'));
    return;
  }
  root.append(h('p', { class: 'muted' },
    'One curve per course, guidance mode and speed band. Hollow markers are assisted runs (hands off, or guidance did most of the steering): ',
    'they are shown apart, are left out of the pass rate and are never the best run.'));
  const charts: Array<{ dispose: () => void }> = [];
  for (const s of series) {
    const cols = curveColumns(s);
    const assisted = s.points.filter((p) => p.assisted).length;
    const plotEl = h('div', {
      class: 'plot progress',
      'data-series': seriesKey(s),
      'data-points': s.points.length,
      'data-assisted': assisted,
      'data-best': s.best_session_id ?? '',
    }, h('h3', null, seriesTitle(s), h('span', { class: 'muted' },
      ` · ${s.points.length} run${s.points.length === 1 ? '' : 's'}${assisted ? `, ${assisted} assisted` : ''}`,
      s.best_session_id ? '' : assisted === s.points.length ? ' · no best run: every run was assisted' : ' · no best run yet')));
    root.append(h('section', { class: 'series', 'data-series': seriesKey(s) }, plotEl, seriesTable(s)));
    charts.push(curveChart(plotEl, cols));
  }
  root.dataset.series = String(series.length);
  return () => charts.forEach((c) => c.dispose());
}
