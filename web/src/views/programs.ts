//! Training programs (`#/programs`) and one program's dashboard
//! (`#/programs/<id>`). Instructors write a program as a JSON document (the
//! server's schema is one click away, and its 400 message is shown as it
//! is), enrol trainees and follow them: each trainee's steps and their
//! baseline / post-test / retention, and the group's with 95 % confidence
//! intervals. Every number is the server's.

import { ApiError, errorText } from '../api/client';
import { createProgram, deleteProgram, enrol, getProgram, listPrograms, programProgress, programSchema, unenrol } from '../api/programs';
import type { GroupComparison, GroupScores, Estimate, ProgramProgress, ProgramView, Step, StepKind, TestScores, TraineeProgress } from '../api/types';
import { isInstructor } from '../app';
import { h, errorBox, formatDateTime, setChildren } from '../lib/dom';
import { STARTER_PROGRAM, STEP_KINDS, guidanceLabel, meanCiText, programJson, runCount, speedLabel, stepText, testText } from '../lib/programs';
import { ciChart } from '../plots/ci';
import { go, type Cleanup } from '../router';

/** The dashboard follows the trainees' runs at this period. */
const REFRESH_MS = 5000;

/** The server's own words for a refused request (a 400 names the step and field; a 409 says why not now); other failures with a hint. */
function serverWords(e: unknown): string {
  return e instanceof ApiError && (e.status === 400 || e.status === 409 || e.status === 422) ? e.message : errorText(e);
}

type TestName = keyof GroupComparison & keyof TraineeProgress['comparison'];
const TESTS: Array<[TestName, string]> = [['baseline', 'baseline'], ['post_test', 'post-test'], ['retention', 'retention']];

function stepSummary(s: Step): string {
  const g = s.kind === 'training' ? `, ${guidanceLabel(s.guidance)}` : '';
  const gap = s.gap_hours != null ? `, ≥ ${s.gap_hours} h later` : '';
  return `${s.runs} × ${s.courses.join(' / ')}, ${speedLabel(s.speed)}${g}${gap}`;
}

function enrolForm(p: ProgramView, onDone: () => void, say: (el: HTMLElement | null) => void): HTMLFormElement {
  const name = h('input', { name: 'trainee', placeholder: 'trainee name', required: true, size: 14 });
  const submit = h('button', { type: 'submit' }, 'Enrol');
  return h('form', {
      class: 'enrol inline',
      'data-program': p.id,
      onsubmit: async (ev: Event) => {
        ev.preventDefault();
        const trainee = name.value.trim();
        if (!trainee) return;
        submit.disabled = true;
        try {
          await enrol(p.id, trainee);
          name.value = '';
          say(null);
          onDone();
        } catch (e) {
          say(errorBox(`Could not enrol ${trainee}: ${serverWords(e)}`));
        } finally {
          submit.disabled = false;
        }
      },
    },
    name, submit,
  );
}

// ---------------------------------------------------------------- the list

export async function programsPage(root: HTMLElement): Promise<Cleanup | void> {
  const msg = h('div');
  const body = h('tbody');
  root.append(
    h('h1', null, 'Training programs'),
    msg,
    h('table', { class: 'programs' },
      h('thead', null, h('tr', null, ...['name', 'steps', 'runs', 'trainees', 'created', isInstructor() ? 'enrol' : '', ''].map((t) => h('th', null, t)))),
      body,
    ),
  );
  if (isInstructor()) root.append(editor(async (created) => go(`/programs/${created.id}`)));
  const say = (el: HTMLElement | null) => setChildren(msg, el);
  const refresh = async () => {
    let list: ProgramView[];
    try {
      list = await listPrograms();
    } catch (e) {
      say(errorBox(`Could not load the programs: ${errorText(e)}`));
      return;
    }
    setChildren(body, list.map((p) => h('tr', { 'data-program': p.id },
      h('td', null, h('a', { href: `#/programs/${p.id}`, class: 'dashboard' }, p.program.name)),
      h('td', null, p.program.steps.map((s) => STEP_KINDS[s.kind]).join(' → ')),
      h('td', { class: 'num' }, String(runCount(p.program))),
      h('td', { class: 'trainees' }, p.trainees.length ? p.trainees.join(', ') : h('span', { class: 'muted' }, 'none')),
      h('td', null, `${formatDateTime(p.created_at)} by ${p.owner}`),
      h('td', null, isInstructor() ? enrolForm(p, () => void refresh(), say) : null),
      h('td', null, isInstructor() ? h('button', { type: 'button', class: 'link delete', onclick: () => void remove(p) }, 'delete') : null),
    )));
    if (list.length === 0) body.append(h('tr', null, h('td', { colspan: 7, class: 'muted' }, isInstructor() ? 'No programs yet: write one above.' : 'You are not enrolled in a program.')));
  };
  const remove = async (p: ProgramView) => {
    if (!confirm(`Delete the program "${p.program.name}" and its enrolments? Its sessions stay.`)) return;
    try {
      await deleteProgram(p.id);
      await refresh();
    } catch (e) {
      say(errorBox(`Could not delete: ${errorText(e)}`));
    }
  };
  await refresh();
}

/** The JSON editor: a starter document, the server's schema on demand, create. */
function editor(onCreated: (p: ProgramView) => Promise<void>): HTMLElement {
  const text = h('textarea', { name: 'program', rows: 12, spellcheck: false, class: 'json' });
  text.value = programJson(STARTER_PROGRAM);
  const msg = h('div', { class: 'editor-msg' });
  const schemaPre = h('pre', { class: 'schema json' }, 'Loading the schema…');
  const schema = h('details', { class: 'schema' }, h('summary', null, 'The program schema (JSON Schema, from GET /api/programs/schema)'), schemaPre);
  let schemaLoaded = false;
  schema.addEventListener('toggle', () => {
    if (!schema.open || schemaLoaded) return;
    schemaLoaded = true;
    programSchema().then(
      (s) => (schemaPre.textContent = JSON.stringify(s, null, 2)),
      (e: unknown) => {
        schemaLoaded = false;
        setChildren(schemaPre, errorBox(`Could not load the schema: ${errorText(e)}`));
      },
    );
  });
  const submit = h('button', { type: 'submit', class: 'primary' }, 'Create program');
  return h('form', {
      class: 'card program-editor',
      style: 'margin-top:1rem',
      onsubmit: async (ev: Event) => {
        ev.preventDefault();
        msg.replaceChildren();
        let doc: unknown;
        try {
          doc = JSON.parse(text.value);
        } catch (e) {
          msg.append(errorBox(`Not JSON: ${errorText(e)}`));
          return;
        }
        submit.disabled = true;
        try {
          await onCreated(await createProgram(doc));
        } catch (e) {
          msg.append(errorBox(serverWords(e)));
        } finally {
          submit.disabled = false;
        }
      },
    },
    h('h2', { style: 'margin-top:0' }, 'New program'),
    h('p', { class: 'muted' },
      'Steps run in order: ', h('code', null, 'baseline'), ', ', h('code', null, 'training'), ', ', h('code', null, 'post_test'), ', ', h('code', null, 'retention'),
      '. Each has ', h('code', null, 'runs'), ', built-in ', h('code', null, 'courses'), ' (driven in turn) and a cruise ', h('code', null, 'speed'),
      '; only training carries ', h('code', null, 'guidance'), ', only retention a ', h('code', null, 'gap_hours'), '.'),
    text,
    schema,
    h('p', null, submit),
    msg,
  );
}

// ---------------------------------------------------------------- one program

function testCell(t: TestScores | null | undefined): HTMLElement {
  return h('td', { class: t ? 'test' : 'test muted' }, testText(t));
}

function traineeRow(t: TraineeProgress, tests: ReadonlyArray<[TestName, string]>, programId: string, onChange: () => void, say: (el: HTMLElement | null) => void): HTMLTableRowElement {
  const next = t.next ? stepText(t.next) : 'complete';
  return h('tr', { 'data-trainee': t.trainee },
    h('th', null, h('a', { href: `#/progress/${encodeURIComponent(t.trainee)}` }, t.trainee)),
    ...t.steps.map((s, i) => h('td', {
        class: `step num ${s.done >= s.runs ? 'done' : s.done > 0 ? 'started' : ''}`.trim(),
        'data-step': i,
        'data-done': s.done,
        'data-runs': s.runs,
        title: `${s.label}: ${s.done} of ${s.runs} runs`,
      }, `${s.done}/${s.runs}`)),
    h('td', { class: 'next' }, next),
    ...tests.map(([k]) => testCell(t.comparison[k])),
    h('td', null, isInstructor()
      ? h('button', { type: 'button', class: 'link', onclick: async () => {
          if (!confirm(`Remove ${t.trainee} from the program? Their sessions stay.`)) return;
          try {
            await unenrol(programId, t.trainee);
            onChange();
          } catch (e) {
            say(errorBox(`Could not remove ${t.trainee}: ${errorText(e)}`));
          }
        } }, 'remove')
      : null),
  );
}

function groupTable(g: GroupComparison, tests: ReadonlyArray<[TestName, string]>): HTMLTableElement {
  const row = (key: TestName, label: string) => {
    const s: GroupScores | null = g[key] ?? null;
    return h('tr', { 'data-test': key },
      h('th', null, label),
      h('td', { class: 'num' }, s ? String(s.pass_rate.n) : '–'),
      h('td', { class: 'num' }, meanCiText(s?.pass_rate, 0, 100, ' %')),
      h('td', { class: 'num' }, meanCiText(s?.cones_hit, 2)),
      h('td', { class: 'num' }, meanCiText(s?.rms_error_deg, 1, 1, '°')),
    );
  };
  return h('table', { class: 'group' },
    h('thead', null, h('tr', null, ...['test', 'trainees', 'pass rate [95 % CI]', 'cones per run [95 % CI]', 'RMS error vs expert [95 % CI]'].map((t, i) => h('th', { class: i > 0 ? 'num' : null }, t)))),
    h('tbody', null, ...tests.map(([k, label]) => row(k, label))),
  );
}

/** The tests a program has (a program need not have a retention test). */
function testsOf(steps: ReadonlyArray<{ kind: StepKind }>): Array<[TestName, string]> {
  const kinds = new Set<string>(steps.map((s) => s.kind));
  return TESTS.filter(([k]) => kinds.has(k));
}

function dashboard(p: ProgramProgress, onChange: () => void, say: (el: HTMLElement | null) => void): HTMLElement[] {
  const steps = p.program.program.steps;
  const labels = p.trainees[0]?.steps.map((s) => s.label) ?? steps.map((s) => s.name ?? STEP_KINDS[s.kind]);
  const kinds: StepKind[] = steps.map((s) => s.kind);
  const tests = testsOf(steps);
  const trainees = h('table', { class: 'trainees' },
    h('thead', null, h('tr', null,
      h('th', null, 'trainee'),
      ...labels.map((l, i) => h('th', { class: 'num', title: kinds[i] ? STEP_KINDS[kinds[i]] : '' }, l)),
      h('th', null, 'next'), ...tests.map(([, label]) => h('th', null, label)), h('th', null, ''),
    )),
    h('tbody', null, ...(p.trainees.length
      ? p.trainees.map((t) => traineeRow(t, tests, p.program.id, onChange, say))
      : [h('tr', null, h('td', { colspan: labels.length + tests.length + 3, class: 'muted' }, 'Nobody is enrolled yet.'))])),
  );
  // A server with no group yet (nobody has a test) sends none.
  const group: GroupComparison = p.group ?? {};
  const bars = (f: (g: GroupScores) => Estimate | null | undefined) => tests.map(([k, label]) => {
    const g = group[k];
    return { label, ci: g ? f(g) ?? null : null };
  });
  return [
    h('h2', null, 'Trainees'),
    h('div', { class: 'scroll' }, trainees),
    h('h2', null, 'The group'),
    h('p', { class: 'muted' }, 'Means over trainees of each trainee\'s test score, with 95 % t-intervals (Student\'s t over trainees; one trainee has no interval). Tests are driven without guidance.'),
    groupTable(group, tests),
    h('div', { class: 'row ci-charts', style: 'margin-top:1rem' },
      h('div', { class: 'plot' }, ciChart('pass rate, % (95 % CI)', bars((g) => g.pass_rate), { scale: 100, unit: '', clamp: [0, 1] })),
      h('div', { class: 'plot' }, ciChart('cones per run (95 % CI)', bars((g) => g.cones_hit), { minHi: 1 })),
      h('div', { class: 'plot' }, ciChart('RMS error vs expert, ° (95 % CI)', bars((g) => g.rms_error_deg), { minHi: 1 })),
    ),
  ];
}

export async function programPage(root: HTMLElement, params: Record<string, string>): Promise<Cleanup | void> {
  const id = params.id ?? '';
  let view: ProgramView;
  try {
    view = await getProgram(id);
  } catch (e) {
    root.append(h('h1', null, 'Program'), errorBox(`Could not load program ${id}: ${errorText(e)}`), h('p', null, h('a', { href: '#/programs' }, 'All programs')));
    return;
  }
  const msg = h('div');
  const loadMsg = h('div');
  const say = (el: HTMLElement | null) => setChildren(msg, el);
  const board = h('div', { class: 'dashboard' });
  const updated = h('span', { class: 'muted' });
  root.append(
    h('h1', null, `Program: ${view.program.name}`),
    view.program.description ? h('p', null, view.program.description) : '',
    h('p', { class: 'controls' },
      h('span', { class: 'muted' }, `created ${formatDateTime(view.created_at)} by ${view.owner} · ${runCount(view.program)} runs`),
      h('a', { href: `#/sessions?program=${encodeURIComponent(id)}` }, 'its sessions'),
      h('a', { href: '#/programs' }, 'all programs'),
      updated,
    ),
    h('ol', { class: 'steps' }, ...view.program.steps.map((s) => h('li', null, h('strong', null, s.name ?? STEP_KINDS[s.kind]), ` (${STEP_KINDS[s.kind]}): ${stepSummary(s)}`))),
    isInstructor() ? h('div', { class: 'row enrol-row' }, h('span', { class: 'muted' }, 'Enrol a trainee'), enrolForm(view, () => void refresh(), say)) : '',
    msg,
    loadMsg,
    board,
  );
  let busy = false;
  const refresh = async () => {
    if (busy) return;
    busy = true;
    try {
      const p = await programProgress(id);
      setChildren(board, dashboard(p, () => void refresh(), say));
      updated.textContent = `updated ${new Date().toLocaleTimeString()}`;
      root.dataset.trainees = String(p.trainees.length);
      loadMsg.replaceChildren();
    } catch (e) {
      setChildren(loadMsg, errorBox(`Could not load the program's progress: ${errorText(e)}`));
    } finally {
      busy = false;
    }
  };
  await refresh();
  const timer = setInterval(() => void refresh(), REFRESH_MS);
  return () => clearInterval(timer);
}
