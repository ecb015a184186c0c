//! Automated runs: a form for `POST /api/runs` (course, trials, mode,
//! driver, guidance, speed, seed), the list of runs, and a run's page that
//! polls `GET /api/runs/{id}` until it is done and shows its per-trial
//! metrics, each trial linked to its stored session.

import { api, errorText } from '../api/client';
import { listCourses } from '../api/courses';
import type { BatchSummary, CourseName, CreateRunBody, DriverChoice, ExpertChoice, GuidanceChoice, ProgramView, RunInfo, RunStarted, TrialResult } from '../api/types';
import { h, setChildren, errorBox } from '../lib/dom';
import { fmt } from '../lib/units';
import { go, type Cleanup } from '../router';
import { isInstructor } from '../app';
import { studyForm, studyResult } from './study';

const POLL_MS = 700;

export interface RunChoices {
  course: CourseName;
  trials: number;
  mode: 'autopilot' | 'trainee';
  driver: DriverChoice;
  guidance: GuidanceChoice;
  speed: 'random' | 'constant';
  kmh: number;
  seed: number;
  expert: ExpertChoice;
}

/** Who gives θd: the shipped CNN or a synthetic expert. */
export const EXPERTS: Array<[ExpertChoice, string]> = [
  ['cnn', 'CNN (shipped model)'],
  ['d1', 'synthetic expert d1'],
  ['d2', 'synthetic expert d2'],
  ['d3', 'synthetic expert d3'],
  ['d4', 'synthetic expert d4'],
];

/** Simulated trainees of a run. */
const DRIVERS: DriverChoice[] = ['novice', 'd1', 'd2', 'd3', 'd4'];

export function runBody(c: RunChoices): CreateRunBody {
  const body: CreateRunBody = {
    course: c.course,
    trials: c.trials,
    mode: c.mode,
    speed: c.speed === 'random' ? { kind: 'random' } : { kind: 'constant', kmh: c.kmh },
    seed: c.seed,
    expert: c.expert,
  };
  if (c.mode === 'trainee') {
    body.driver = c.driver;
    body.guidance = c.guidance;
  }
  return body;
}

/** Columns of the trial table: the CLI's metric names, in display order. */
export const TRIAL_COLUMNS: Array<[string, string, number]> = [
  ['completed', 'done', 0],
  ['cones_hit', 'cones', 0],
  ['duration_s', 'time, s', 1],
  ['speed_min_kmh', 'v min', 0],
  ['speed_max_kmh', 'v max', 0],
  ['peak_wheel_angle_deg', 'peak wheel °', 1],
  ['rms_error_vs_expert_deg', 'RMS err °', 2],
  ['reversal_rate_per_min', 'reversals/min', 1],
  ['peak_lateral_accel_mps2', 'peak a_y', 2],
  ['mean_authority', 'authority', 2],
];

/** A trial's metrics by name (the CLI's names). */
export function trialMetrics(t: TrialResult): Record<string, unknown> {
  return t as unknown as Record<string, unknown>;
}

function cell(v: unknown, digits: number): string {
  if (typeof v === 'boolean') return v ? 'yes' : 'no';
  if (typeof v === 'number') return fmt(v, digits);
  return v == null ? '–' : String(v);
}

function trialTable(trials: readonly TrialResult[]): HTMLTableElement {
  return h('table', { class: 'trials' },
    h('thead', null, h('tr', null, h('th', null, '#'), ...TRIAL_COLUMNS.map(([, label]) => h('th', { class: 'num' }, label)), h('th', null, 'session'))),
    h('tbody', null, ...trials.map((t, i) => {
      const m = trialMetrics(t);
      return h('tr', { 'data-trial': i },
        h('td', null, String(i + 1)),
        ...TRIAL_COLUMNS.map(([k, , d]) => h('td', { class: 'num' }, cell(m[k], d))),
        h('td', null, t.session_id ? h('a', { href: `#/sessions/${t.session_id}` }, 'review') : '–'));
    })),
  );
}

/** Labels with units of a run's aggregate metrics (`BatchSummary`). */
const SUMMARY_LABELS: Record<string, string> = {
  success_rate: 'success rate (completed, cone-free)',
  completed: 'trials completed',
  cone_free: 'trials cone-free',
  total_cones_hit: 'cones hit, all trials',
  mean_peak_wheel_angle_deg: 'mean peak wheel angle, °',
  mean_rms_steering_rate_degps: 'mean RMS steering rate, °/s',
  mean_reversal_rate_per_min: 'mean steering reversals per minute',
  mean_peak_lateral_accel_mps2: 'mean peak lateral acceleration, m/s²',
  mean_rms_error_vs_expert_deg: 'mean RMS error vs expert, °',
};

function summaryTable(summary: BatchSummary | null | undefined): HTMLElement | null {
  if (!summary) return null;
  const rows = Object.entries(summary).filter(([, v]) => typeof v === 'number');
  return h('table', { class: 'run-summary' }, h('tbody', null, ...rows.map(([k, v]) => {
    const text = k === 'success_rate' ? `${fmt(v * 100, 1)} %` : Number.isInteger(v) ? String(v) : fmt(v, 2);
    return h('tr', null, h('th', null, SUMMARY_LABELS[k] ?? k.replace(/_/g, ' ')), h('td', { class: 'num' }, text));
  })));
}

export async function runsPage(root: HTMLElement): Promise<Cleanup | void> {
  const msg = h('div');
  const course = h('select', { name: 'course' });
  const trials = h('input', { type: 'number', name: 'trials', min: 1, max: 200, value: 3 });
  const mode = h('select', { name: 'mode' }, h('option', { value: 'autopilot' }, 'autopilot (CNN + PD, hands off)'), h('option', { value: 'trainee' }, 'simulated trainee with guidance'));
  const driver = h('select', { name: 'driver' }, ...DRIVERS.map((d) => h('option', { value: d }, d)));
  const guidance = h('select', { name: 'guidance' }, ...['fading', 'fixed', 'off'].map((g) => h('option', { value: g }, g)));
  const speed = h('select', { name: 'speed' }, h('option', { value: 'random' }, 'random profiles 15–60 km/h'), h('option', { value: 'constant' }, 'constant'));
  const kmh = h('input', { type: 'number', name: 'kmh', min: 5, max: 80, value: 40 });
  const seed = h('input', { type: 'number', name: 'seed', min: 0, value: 1 });
  const expert = h('select', { name: 'expert' }, ...EXPERTS.map(([v, label]) => h('option', { value: v }, label)));
  const traineeOnly = [h('label', null, 'Driver', driver), h('label', null, 'Guidance', guidance)];
  const kmhLabel = h('label', null, 'km/h', kmh);
  const sync = () => {
    traineeOnly.forEach((l) => (l.hidden = mode.value !== 'trainee'));
    kmhLabel.hidden = speed.value !== 'constant';
  };
  mode.addEventListener('change', sync);
  speed.addEventListener('change', sync);
  sync();
  const submit = h('button', { type: 'submit', class: 'primary' }, 'Launch run');
  const list = h('tbody');
  const studyHolder = h('div');
  root.append(
    h('h1', null, 'Automated runs'),
    h('p', { class: 'muted' }, 'Trials run headless on the server, faster than real time; each trial is stored as a session you can review.'),
    h('form', {
        class: 'card row',
        onsubmit: async (e: Event) => {
          e.preventDefault();
          submit.disabled = true;
          msg.replaceChildren();
          try {
            const r = await api<RunStarted>('/api/runs', {
              method: 'POST',
              body: runBody({ course: course.value as CourseName, trials: Number(trials.value), mode: mode.value as RunChoices['mode'], driver: driver.value as DriverChoice, guidance: guidance.value as RunChoices['guidance'], speed: speed.value as RunChoices['speed'], kmh: Number(kmh.value), seed: Number(seed.value), expert: expert.value as ExpertChoice }),
            });
            go(`/runs/${r.id}`);
          } catch (err) {
            msg.append(errorBox(`Could not launch the run: ${errorText(err)}`));
            submit.disabled = false;
          }
        },
      },
      h('label', null, 'Course', course), h('label', null, 'Trials', trials), h('label', null, 'Mode', mode), ...traineeOnly,
      h('label', null, 'Expert', expert), h('label', null, 'Speed', speed), kmhLabel, h('label', null, 'Seed', seed), submit,
    ),
    msg,
    studyHolder,
    h('h2', null, 'Runs'),
    h('table', { class: 'runs' }, h('thead', null, h('tr', null, ...['run', 'status', 'trials', ''].map((t) => h('th', null, t)))), list),
  );
  try {
    const programs = isInstructor() ? await api<ProgramView[]>('/api/programs') : [];
    studyHolder.replaceChildren(studyForm(programs));
  } catch (e) {
    studyHolder.replaceChildren(errorBox(`Could not load the programs: ${errorText(e)}`));
  }
  try {
    for (const c of await listCourses()) course.append(h('option', { value: c.name }, c.name));
  } catch (e) {
    msg.append(errorBox(`Could not load the courses: ${errorText(e)}`));
  }
  const refresh = async () => {
    try {
      const runs = await api<RunInfo[]>('/api/runs');
      setChildren(list, runs.map((run) => h('tr', null, h('td', null, h('code', null, run.id)), h('td', null, run.status), h('td', null, `${run.trials_done} / ${requested(run)}`), h('td', null, h('a', { href: `#/runs/${run.id}` }, 'open')))));
      if (runs.length === 0) list.append(h('tr', null, h('td', { colspan: 4, class: 'muted' }, 'No runs yet.')));
    } catch (e) {
      setChildren(list, h('tr', null, h('td', { colspan: 4 }, errorBox(`Could not list the runs: ${errorText(e)}`))));
    }
  };
  await refresh();
  const timer = setInterval(() => void refresh(), 3000);
  return () => clearInterval(timer);
}

/** Trials asked for, or a study's simulated runs once known. */
export function requested(run: RunInfo): string {
  if ('trials' in run.request) return String(run.request.trials);
  return run.study ? String(run.study.runs) : `study, ${run.request.learners} learners per group`;
}

export async function runPage(root: HTMLElement, params: Record<string, string>): Promise<Cleanup | void> {
  const id = params.id ?? '';
  const status = h('span', { class: 'badge run-status' }, '…');
  const progress = h('span', { class: 'muted' });
  const body = h('div');
  const msg = h('div');
  root.append(h('h1', null, 'Automated run ', h('code', null, id)), h('p', { class: 'controls' }, status, progress, h('a', { href: '#/runs' }, 'all runs')), msg, body);
  let timer: ReturnType<typeof setTimeout> | null = null;
  let stopped = false;
  const poll = async () => {
    try {
      const run = await api<RunInfo>(`/api/runs/${encodeURIComponent(id)}`);
      status.textContent = run.status;
      status.className = `badge run-status ${run.status === 'done' ? 'ok' : run.status === 'failed' ? 'live' : ''}`;
      root.dataset.runStatus = run.status;
      progress.textContent = `${run.trials_done} trial${run.trials_done === 1 ? '' : 's'} done`;
      msg.replaceChildren();
      if (run.status === 'failed') msg.append(errorBox(`The run failed: ${run.error ?? 'no reason given'}`));
      if ('kind' in run.request) {
        progress.textContent = `${run.trials_done} simulated run${run.trials_done === 1 ? '' : 's'} done`;
        setChildren(body, run.study ? studyResult(run.study) : h('p', { class: 'muted' }, 'The study is running.'));
      } else {
        setChildren(body, summaryTable(run.summary) ? [h('h2', null, 'Summary'), summaryTable(run.summary)] : null, h('h2', null, 'Trials'), trialTable(run.trials));
      }
      if (run.status === 'running' && !stopped) timer = setTimeout(() => void poll(), POLL_MS);
    } catch (e) {
      msg.replaceChildren(errorBox(`Could not load run ${id}: ${errorText(e)}`));
      if (!stopped) timer = setTimeout(() => void poll(), POLL_MS * 4);
    }
  };
  await poll();
  return () => {
    stopped = true;
    if (timer) clearTimeout(timer);
  };
}
