//! The review of one session: the server's verdict with its fail reasons
//! (also marked on the path), assistance and score; a replay (play, pause,
//! scrub, in either view, a cursor on every chart); settings, metrics
//! table, events, and uPlot charts of the path through the cone sets and
//! the heading along the course (each with the expert's path from the
//! server), steering (driver vs expert), speed, guidance torque (on a ± τ_max
//! axis) and authority; a download link for the MCAP file.
//! The path chart draws the geometry recorded with the session (in the
//! trace, else `GET /api/sessions/{id}/geometry`); without one (a recording
//! that lost its meta record) the rest of the review still shows.

import { api, errorText, saveRecording } from '../api/client';
import { getExpertPath, getGeometry, getSession } from '../api/sessions';
import type { ExpertPath, Geometry, SessionInfo, SummaryRecord, Trace } from '../api/types';
import { h, errorBox, formatDateTime } from '../lib/dom';
import { attempts, columns, eventLabel, eventTimeText, timedEvents, unwrappedDeg } from '../lib/trace';
import { degFromRad, fmt, formatLapTime, kmhFromMps } from '../lib/units';
import { assistanceRows, reasonLines, reasonPlace, scoreText, verdictOf, verdictWord } from '../lib/verdict';
import { COLORS, headingChart, pathChart, timeChart, type Chart, type ExpertTrace, type PathMark } from '../plots/plots';
import { torqueAxisRange } from '../plots/scales';
import type { Cleanup } from '../router';
import { isInstructor } from '../app';
import { verdictBadges } from './drive/summary';
import { torqueMaxOf } from './drive/session';
import { Replay } from './replay';

export function loadTrace(id: string): Promise<Trace> {
  return api<Trace>(`/api/sessions/${encodeURIComponent(id)}/trace`);
}

/** Labels with units of the named metrics (`SummaryRecord.metrics`); others show their key. */
const METRIC_LABELS: Record<string, string> = {
  rms_error_vs_expert_deg: 'RMS error vs expert, °',
  mean_authority: 'mean guidance authority',
  rms_steering_rate_degps: 'RMS steering rate, °/s',
  reversal_rate_per_min: 'steering reversals per minute',
  peak_lateral_jerk_mps3: 'peak lateral jerk, m/s³',
  torque_limit_hits: 'torque-limit hits',
  expert_failures: 'expert failures',
  mean_speed_kmh: 'mean speed, km/h',
};
/** Named metrics that count things (shown without decimals). */
const COUNT_METRICS = new Set(['torque_limit_hits', 'expert_failures']);
/** Named metrics that repeat a summary field (shown once, from the field). */
const METRIC_DUPLICATES = new Set(['score', 'passed', 'assisted', 'hands_off_s', 'guidance_work_share', 'cones_hit', 'sets_entered', 'duration_s', 'speed_min_kmh', 'speed_max_kmh', 'peak_wheel_angle_deg', 'peak_lateral_accel_mps2', 'completed', 'off_road_ticks']);

/** Metric rows: summary fields in display units, then the other named metrics. */
export function metricRows(s: SummaryRecord): Array<[string, string]> {
  const v = verdictOf(s);
  const rows: Array<[string, string]> = [
    ['verdict', v ? (v.passed ? 'pass' : 'fail') : 'not judged'],
    ['score', scoreText(s)],
    // "Completed" is the verdict's (the finish crossed on the road); an old recording only knows it crossed the line.
    ['completed', v ? (v.completed ? 'yes' : 'no') : `not judged (finish line ${s.completed ? '' : 'not '}crossed)`],
    ...assistanceRows(s.assistance),
    ['duration', formatLapTime(s.duration_s)],
    ['cones hit', String(s.cones_hit)],
    ['cone-set areas entered', String(s.sets_entered)],
    ['off road, s', fmt(s.off_road_ticks / 30, 1)],
    ['speed min–max, km/h', `${fmt(kmhFromMps(s.speed_min_mps), 1)} – ${fmt(kmhFromMps(s.speed_max_mps), 1)}`],
    ['peak wheel angle, °', fmt(degFromRad(s.peak_wheel_angle_rad), 1)],
    ['peak lateral acceleration, m/s²', fmt(s.peak_lateral_accel_mps2, 2)],
  ];
  for (const [k, v] of Object.entries(s.metrics)) {
    if (METRIC_DUPLICATES.has(k)) continue;
    rows.push([METRIC_LABELS[k] ?? k.replace(/_/g, ' '), COUNT_METRICS.has(k) ? String(v) : fmt(v, 2)]);
  }
  return rows;
}

export async function reviewPage(root: HTMLElement, params: Record<string, string>): Promise<Cleanup | void> {
  const id = params.id ?? '';
  let info: SessionInfo;
  let trace: Trace;
  root.append(h('p', { class: 'muted' }, 'Loading the session…'));
  // The expert's path on this course, for the path and heading charts and the replay's ghost
  // (asked for at once, beside the trace; the review draws without it if it fails).
  const expertP: Promise<ExpertPath | null> = getExpertPath(id).catch(() => null);
  try {
    [info, trace] = await Promise.all([getSession(id), loadTrace(id)]);
  } catch (e) {
    root.replaceChildren(h('h1', null, 'Review'), errorBox(`Could not load session ${id}: ${errorText(e)}`), h('p', null, h('a', { href: '#/sessions' }, 'Back to the sessions')));
    return;
  }
  // The recording's own geometry (it may have been a custom course).
  const geometry: Geometry | null = trace.geometry ?? (await getGeometry(id).catch(() => null));
  const expertPath = trace.ticks.length > 0 && geometry ? await expertP : null;
  root.replaceChildren();
  const summary = info.summary ?? trace.summary ?? null;
  const cols = columns(trace.ticks);
  const events = timedEvents(trace.ticks, trace.events);
  const hits = new Set<number>();
  for (const e of events) if (e.event.kind === 'cone_hit') hits.add(e.event.cone);

  const verdict = summary ? verdictOf(summary) : null;
  root.append(
    h('h1', null, `Review: ${info.trainee} · ${info.mode} · ${info.course} · guidance ${info.guidance}`),
    h('p', { class: 'controls' },
      h('span', { class: 'muted' }, `started ${formatDateTime(info.created_at)} · ${info.state} · ${trace.ticks.length} ticks${attempts(trace.ticks).length > 1 ? ` · ${attempts(trace.ticks).length} attempts (reset)` : ''}`),
      info.live ? h('a', { href: `#/live/${id}` }, 'watch live') : h('a', { href: `/api/sessions/${id}/recording`, download: `${id}.mcap`, class: 'download', onclick: saveRecording(id) }, 'Download MCAP (opens in Foxglove)'),
      h('a', { href: `#/progress/${encodeURIComponent(info.trainee)}` }, `${info.trainee}'s progress`),
      info.program && isInstructor() ? h('a', { href: `#/programs/${encodeURIComponent(info.program.program_id)}`, class: 'program-link' }, `program run (step ${info.program.step + 1})`) : null,
    ),
  );
  if (trace.ticks.length === 0) root.append(h('p', { class: 'muted' }, 'This session has no ticks recorded.'));
  if (summary) root.append(verdictCard(summary));

  const panel = (title: string, cls: string) => {
    const el = h('div', { class: `plot ${cls}` }, h('h3', null, title));
    return el;
  };
  const pathEl = panel(`Path through the cone sets (cf. paper Figs. 9–10)${expertPath ? `, with the path expert ${expertPath.expert} drives` : ''}`, 'path');
  const headingEl = panel('Heading along the course (cf. Fig. 12)', 'heading');
  const steerEl = panel('Steering-wheel angle: driver vs expert (cf. Fig. 8)', 'steer');
  const speedEl = panel('Speed (cf. Fig. 11)', 'speed');
  const torqueEl = panel('Guidance torque and authority', 'torque');
  const metrics = h('table', { class: 'metrics' }, h('tbody', null, ...(summary ? metricRows(summary) : [['summary', 'not available yet']] as Array<[string, string]>).map(([k, v]) => h('tr', null, h('th', null, k), h('td', { class: 'num' }, v)))));
  const eventsTable = h('table', { class: 'events' },
    h('thead', null, h('tr', null, h('th', { class: 'num' }, 'time, s'), h('th', null, 'event'))),
    h('tbody', null, ...events.filter((e) => e.event.kind !== 'set_entered' || events.length < 60).map((e) => h('tr', null, h('td', { class: 'num', title: e.until_s != null ? 'recorded between ticks: at one of the ticks in this span' : null }, eventTimeText(e)), h('td', null, eventLabel(e.event))))),
  );
  const replaySlot = h('div');
  root.append(
    replaySlot,
    pathEl,
    h('div', { class: 'grid2', style: 'margin-top:1rem' }, headingEl, steerEl),
    h('div', { class: 'grid2', style: 'margin-top:1rem' }, speedEl, torqueEl),
    h('div', { class: 'grid2', style: 'margin-top:1rem' },
      h('div', { class: 'card' }, h('h3', null, 'Metrics'), metrics),
      h('div', { class: 'card' }, h('h3', null, `Events (${events.length})`), eventsTable),
    ),
  );

  const charts: Chart[] = [];
  const runs = attempts(trace.ticks);
  const marks: PathMark[] = (verdict?.reasons ?? []).map((r, i) => ({ x_m: r.x_m, y_m: r.y_m, label: String(i + 1) }));
  const expert: ExpertTrace | null = expertPath
    ? { x_m: expertPath.points.map((p) => p.x_m), y_m: expertPath.points.map((p) => p.y_m), heading_deg: unwrappedDeg(expertPath.points.map((p) => p.heading_rad)) }
    : null;
  const path = geometry ? pathChart(pathEl, geometry, cols, runs, hits, marks, expert) : null;
  if (path) charts.push(path);
  else pathEl.append(h('p', { class: 'muted' }, 'The server has no course geometry for this recording, so the path cannot be drawn.'));
  pathEl.dataset.expert = String(expert != null);
  charts.push(headingChart(headingEl, geometry, cols, runs, expert));
  charts.push(timeChart(steerEl, cols.t_s, [
    { label: 'driver (wheel), °', values: cols.wheel_deg, stroke: COLORS.driver },
    { label: 'expert, °', values: cols.expert_deg, stroke: COLORS.expert },
    { label: 'hand, °', values: cols.hand_deg, stroke: COLORS.hand, dash: [4, 4] },
  ], events, 'wheel angle, °'));
  charts.push(timeChart(speedEl, cols.t_s, [
    { label: 'speed, km/h', values: cols.speed_kmh, stroke: COLORS.speed },
    { label: 'speed command, km/h', values: cols.speed_cmd_kmh, stroke: COLORS.cmd, dash: [4, 4] },
  ], events, 'km/h'));
  const torqueRange = torqueAxisRange(cols.torque_nm, torqueMaxOf(info.settings));
  charts.push(timeChart(torqueEl, cols.t_s, [
    { label: 'guidance torque, N·m', values: cols.torque_nm, stroke: COLORS.torque },
    { label: 'authority', values: cols.authority, stroke: COLORS.authority, scale: 'y2' },
  ], events, 'N·m', 'authority', torqueRange));
  root.dataset.plots = String(charts.length);
  let replay: Replay | null = null;
  if (trace.ticks.length > 0) {
    replay = new Replay({ ticks: trace.ticks, times: cols.t_s, events, runs, geometry, charts, pathChart: path });
    if (expertPath) replay.setExpertPath(expertPath.points);
    replaySlot.replaceWith(replay.el);
  }
  if (summary?.score != null) root.dataset.score = String(summary.score);
  root.dataset.verdict = (summary && verdictWord(summary)) ?? 'none';
  return () => {
    replay?.dispose();
    charts.forEach((c) => c.dispose());
  };
}


/** The verdict at the top of the review: pass or fail, the reasons numbered as on the path, the assistance. */
function verdictCard(s: SummaryRecord): HTMLElement {
  const v = verdictOf(s);
  const lines = v ? reasonLines(v) : [];
  return h('div', { class: 'card verdict-card' },
    h('div', { class: 'row', style: 'align-items:center' },
      verdictBadges(s),
      h('span', { class: 'score-inline', title: 'score, 0–100 (the server\'s)' }, `score ${scoreText(s)}`, s.score == null ? '' : ' / 100'),
      v?.completed ? h('span', { class: 'badge ok completed' }, 'Course completed') : null,
      h('span', { class: 'muted' }, assistanceRows(s.assistance).slice(0, 2).map(([k, val]) => `${k} ${val}`).join(' · ')),
    ),
    v
      ? v.passed
        ? h('p', { class: 'muted' }, 'No fail reason: no cone touched, no cone-set area entered, on the road throughout, no spin, finished on the road.')
        : h('ol', { class: 'reasons' }, ...lines.map((l, i) => {
            const r = v.reasons[i];
            return h('li', { 'data-kind': r?.kind ?? 'omitted', title: r ? reasonPlace(r) : null }, l);
          }))
      : h('p', { class: 'muted' }, 'Recorded before runs were judged: no verdict, no score.'),
  );
}
