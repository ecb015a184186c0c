//! Studies on the runs pages: a form for `POST /api/runs` with
//! `kind: "study"` (simulated learners in groups through a training
//! program: the shipped default or a stored one), and a study's result —
//! per group, its tests (baseline, post-test, retention, all without
//! guidance) with the server's 95 % intervals, as a table and error-bar
//! charts. Every number is the server's.

import { api, errorText } from '../api/client';
import type { CreateStudyBody, ExpertChoice, GroupResult, ProgramView, RunStarted, StudyResult } from '../api/types';
import { h, errorBox } from '../lib/dom';
import { meanCiText } from '../lib/programs';
import { ciChart } from '../plots/ci';
import { go } from '../router';
import { EXPERTS } from './runs';

/** The request of the study form. */
export function studyBody(learners: number, seed: number, expert: ExpertChoice, programId: string): CreateStudyBody {
  const body: CreateStudyBody = { kind: 'study', learners, seed, expert };
  if (programId) body.program_id = programId;
  return body;
}

/** The study form; `programs` fills the program choice (the default first). */
export function studyForm(programs: readonly ProgramView[]): HTMLElement {
  const msg = h('div');
  const learners = h('input', { type: 'number', name: 'learners', min: 1, max: 200, value: 20 });
  const seed = h('input', { type: 'number', name: 'study-seed', min: 0, value: 1 });
  const expert = h('select', { name: 'study-expert' }, ...EXPERTS.map(([v, label]) => h('option', { value: v }, label)));
  const program = h('select', { name: 'program' }, h('option', { value: '' }, 'Slalom basics (shipped default)'),
    ...programs.map((p) => h('option', { value: p.id }, p.program.name)));
  const submit = h('button', { type: 'submit', class: 'primary' }, 'Run study');
  return h('form', {
      class: 'card row study-form',
      onsubmit: async (e: Event) => {
        e.preventDefault();
        submit.disabled = true;
        msg.replaceChildren();
        try {
          const r = await api<RunStarted>('/api/runs', { method: 'POST', body: studyBody(Number(learners.value), Number(seed.value), expert.value as ExpertChoice, program.value) });
          go(`/runs/${r.id}`);
        } catch (err) {
          msg.append(errorBox(`Could not start the study: ${errorText(err)}`));
          submit.disabled = false;
        }
      },
    },
    h('strong', null, 'Study of simulated learners'),
    h('label', null, 'Program', program), h('label', null, 'Learners per group', learners), h('label', null, 'Expert', expert), h('label', null, 'Seed', seed), submit, msg,
  );
}

const TESTS = ['baseline', 'post_test', 'retention'] as const;

function groupRows(g: GroupResult): HTMLElement[] {
  return g.steps.filter((s) => (TESTS as readonly string[]).includes(s.kind)).map((s) =>
    h('tr', { 'data-group': g.guidance, 'data-kind': s.kind },
      h('td', null, g.guidance), h('td', null, s.label), h('td', { class: 'num' }, String(s.runs)),
      h('td', { class: 'num' }, meanCiText(s.pass_rate, 0, 100, ' %')),
      h('td', { class: 'num' }, meanCiText(s.cone_hits, 2)),
      h('td', { class: 'num' }, meanCiText(s.rms_error_vs_expert_deg, 1)),
      h('td', { class: 'num' }, meanCiText(s.skill, 2))));
}

/** A study's result: the tests of each group, then charts of the pass rate and cone hits per test. */
export function studyResult(r: StudyResult): HTMLElement {
  const table = h('table', { class: 'study-result' },
    h('thead', null, h('tr', null, ...['group', 'test', 'runs', 'pass rate', 'cones / run', 'RMS error vs expert, °', 'skill (model)'].map((t) => h('th', null, t)))),
    h('tbody', null, ...r.groups.flatMap(groupRows)));
  const charts = TESTS.map((kind) => {
    const bars = r.groups.map((g) => ({ label: g.guidance, ci: g.steps.find((s) => s.kind === kind)?.pass_rate ?? null }));
    return ciChart(`pass rate, ${kind.replace('_', '-')}`, bars, { scale: 100, unit: ' %', clamp: [0, 1] });
  });
  return h('section', { class: 'study' },
    h('h2', null, `Study: ${r.program}`),
    h('p', { class: 'muted' }, `${r.learners} learners per group, seed ${r.seed}, expert ${r.expert}, ${r.runs} simulated runs. Tests are driven without guidance; means over learners with 95 % t intervals (docs/learners.md).`),
    table, h('div', { class: 'ci-charts' }, ...charts));
}
