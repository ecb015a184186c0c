// End-to-end, training programs (issue 13): the server runs with tokens.
// An instructor writes a program on the Programs page (a refused document
// shows the server's message naming the step), creates it and enrols a
// trainee. The trainee, signed in in another browser context, is offered
// the next step on the drive page, drives the baseline test and one
// training run from it, and sees the step after. The instructor's dashboard
// then shows both steps done (baseline 1/1, training 1/2) and the
// trainee's and the group's baseline.
//
// The program is short and fast (ISO 3888-2 at a constant 60 km/h) so each
// run ends by itself at the finish line in seconds; a run may fail: the
// test checks it is recorded against its step, not that it passes.
import { after, before, test } from 'node:test';
import assert from 'node:assert/strict';
import { mkdtempSync, rmSync, writeFileSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { outDir, poll, startBrowser, startServer, watch } from './harness.mjs';

const TOKENS = { ines: 'instructor-token-e2e-programs-0123456789', ana: 'trainee-token-ana-programs-0123456789' };
const PROGRAM = {
  name: 'e2e quick lane change',
  description: 'One baseline run, two guided runs, one post-test.',
  steps: [
    { kind: 'baseline', runs: 1, courses: ['iso3888-2'], speed: { kind: 'constant', kmh: 60 } },
    { kind: 'training', runs: 2, courses: ['iso3888-2'], speed: { kind: 'constant', kmh: 60 }, guidance: { mode: 'fixed' } },
    { kind: 'post_test', runs: 1, courses: ['iso3888-2'], speed: { kind: 'constant', kmh: 60 } },
  ],
};
/** A run that does not end by itself (a spin) is finished by the trainee after this long. */
const RUN_TIMEOUT_MS = 30000;

let server;
let browser;
let confDir;

before(async () => {
  confDir = mkdtempSync(join(tmpdir(), 'drivecoach-e2e-conf-'));
  const conf = join(confDir, 'drivecoach.toml');
  writeFileSync(conf, `[auth]\nmode = "tokens"\n` +
    `[[auth.tokens]]\ntoken = "${TOKENS.ines}"\nrole = "instructor"\nname = "ines"\n` +
    `[[auth.tokens]]\ntoken = "${TOKENS.ana}"\nrole = "trainee"\nname = "ana"\n`);
  server = await startServer(['--config', conf]);
  browser = await startBrowser();
});

after(async () => {
  await browser?.close();
  await server?.stop();
  if (confDir) rmSync(confDir, { recursive: true, force: true });
});

async function signIn(context, token) {
  const page = await context.newPage();
  await page.goto(`${server.url}/`);
  await page.waitForSelector('input[name=token]');
  await page.fill('input[name=token]', token);
  await page.click('form button[type=submit]');
  await page.waitForSelector('#who .badge');
  return page;
}

const asApi = (token) => async (path) => {
  const r = await fetch(`${server.url}${path}`, { headers: { Authorization: `Bearer ${token}` } });
  const text = await r.text();
  assert.equal(r.status, 200, `${path}: ${text}`);
  return JSON.parse(text);
};

/** From the drive page: start the offered step of the program and drive it to its end. */
async function driveOfferedStep(page, programId, expected) {
  await page.goto(`${server.url}/#/drive`);
  const offer = `.next-steps .program-step[data-program="${programId}"]`;
  await page.waitForSelector(offer);
  const text = (await page.textContent(`${offer} .next-text`)).trim();
  assert.match(text, expected);
  await page.click(`${offer} button.program-start`);
  await page.waitForURL(/#\/drive\/[^/]+$/);
  const id = decodeURIComponent(page.url().split('/').pop());
  await page.waitForSelector('.conn.open');
  await page.click('button[data-command=start]');
  try {
    await page.waitForSelector('dialog.summary[open]', { timeout: RUN_TIMEOUT_MS });
  } catch {
    await page.click('button[data-command=finish]');
    await page.waitForSelector('dialog.summary[open]', { timeout: 15000 });
  }
  return { id, text };
}

test('an instructor creates a program and enrols a trainee, who drives the baseline and a training run; the dashboard shows both', async () => {
  const instructor = await browser.newContext({ viewport: { width: 1400, height: 900 } });
  const trainee = await browser.newContext({ viewport: { width: 1400, height: 900 } });
  const ines = await signIn(instructor, TOKENS.ines);
  const inesErrors = watch(ines);

  // The Programs page, from the navigation.
  await ines.click('#nav a[href="#/programs"]');
  await ines.waitForSelector('textarea[name=program]');
  const starter = JSON.parse(await ines.inputValue('textarea[name=program]'));
  assert.ok(Array.isArray(starter.steps) && starter.steps.length > 0, 'the editor starts from a program');
  await ines.click('details.schema summary');
  await ines.waitForFunction(() => /"\$schema"|"properties"/.test(document.querySelector('pre.schema')?.textContent ?? ''));

  // A refused document: the server's words, naming the step.
  const bad = { ...PROGRAM, steps: [{ ...PROGRAM.steps[0], guidance: { mode: 'fixed' } }, ...PROGRAM.steps.slice(1)] };
  await ines.fill('textarea[name=program]', JSON.stringify(bad, null, 2));
  await ines.click('form.program-editor button[type=submit]');
  const refused = await ines.waitForSelector('.editor-msg .error');
  assert.match(await refused.textContent(), /step 1 \(baseline\).*guidance/);

  // The real one.
  await ines.fill('textarea[name=program]', JSON.stringify(PROGRAM, null, 2));
  await ines.click('form.program-editor button[type=submit]');
  await ines.waitForURL(/#\/programs\/[^/]+$/);
  const programId = decodeURIComponent(ines.url().split('/').pop());
  assert.match(await ines.textContent('h1'), /e2e quick lane change/);

  // Enrol the trainee.
  await ines.fill('form.enrol input[name=trainee]', 'ana');
  await ines.click('form.enrol button[type=submit]');
  await ines.waitForSelector('table.trainees tr[data-trainee="ana"]');
  assert.equal(await ines.textContent('tr[data-trainee="ana"] td[data-step="0"]'), '0/1');
  const api = asApi(TOKENS.ines);
  assert.deepEqual((await api(`/api/programs/${programId}`)).trainees, ['ana']);

  // The trainee is offered the baseline on the drive page and drives it.
  const ana = await signIn(trainee, TOKENS.ana);
  const anaErrors = watch(ana);
  const baseline = await driveOfferedStep(ana, programId, /^Program e2e quick lane change — baseline 1, run 1 of 1: iso3888-2, 60 km\/h, guidance off$/);
  await ana.screenshot({ path: join(outDir, 'program-baseline-summary.png') });
  const baseView = await api(`/api/sessions/${baseline.id}`);
  assert.equal(baseView.course, 'iso3888-2');
  assert.equal(baseView.guidance, 'off', 'a test has no guidance');
  assert.deepEqual(baseView.program, { program_id: programId, step: 0 });

  // Then the first training run, with guidance.
  const training = await driveOfferedStep(ana, programId, /training 2, run 1 of 2: iso3888-2, 60 km\/h, fixed guidance$/);
  const trainView = await api(`/api/sessions/${training.id}`);
  assert.equal(trainView.guidance, 'fixed');
  assert.deepEqual(trainView.program, { program_id: programId, step: 1 });

  // The drive page now offers the second training run.
  await ana.goto(`${server.url}/#/drive`);
  await ana.waitForFunction((id) => /run 2 of 2/.test(document.querySelector(`.program-step[data-program="${id}"] .next-text`)?.textContent ?? ''), programId);
  await ana.screenshot({ path: join(outDir, 'program-next-step.png') });

  // The dashboard: baseline 1/1, training 1/2, and the baseline scores.
  await ines.goto(`${server.url}/#/programs/${programId}`);
  const row = 'table.trainees tr[data-trainee="ana"]';
  await poll(async () => (await ines.textContent(`${row} td[data-step="1"]`).catch(() => '')) === '1/2', { what: 'training 1/2 on the dashboard' });
  assert.equal(await ines.textContent(`${row} td[data-step="0"]`), '1/1');
  assert.match(await ines.getAttribute(`${row} td[data-step="0"]`, 'class'), /done/);
  assert.equal(await ines.textContent(`${row} td[data-step="2"]`), '0/1');
  assert.match(await ines.textContent(`${row} td.next`), /training 2, run 2 of 2/);
  const progress = await api(`/api/programs/${programId}/progress`);
  const mine = progress.trainees.find((t) => t.trainee === 'ana');
  assert.deepEqual(mine.steps.map((s) => [s.done, s.runs]), [[1, 1], [1, 2], [0, 1]]);
  assert.deepEqual(mine.steps[0].sessions, [baseline.id]);
  assert.deepEqual(mine.steps[1].sessions, [training.id]);
  assert.ok(mine.comparison.baseline, 'the baseline is scored');
  assert.match(await ines.textContent(`${row}`), /pass \d+ %/);
  assert.equal(await ines.textContent('table.group tr[data-test="baseline"] td:nth-child(2)'), '1');
  assert.ok(await ines.$('.ci-chart .ci-bar[data-label="baseline"]'), 'the group baseline is charted');
  await ines.screenshot({ path: join(outDir, 'program-dashboard.png'), fullPage: true });

  // The program's sessions, from the dashboard link.
  await ines.click(`a[href="#/sessions?program=${programId}"]`);
  await ines.waitForSelector(`tr[data-session="${baseline.id}"]`);
  await ines.waitForSelector(`tr[data-session="${training.id}"]`);

  assert.deepEqual(inesErrors.filter((e) => !/status of 400/.test(e)), [], 'only the refused document failed');
  assert.deepEqual(anaErrors, []);
  await instructor.close();
  await trainee.close();
});

test('an instructor runs a study of simulated learners on a stored program and reads its result', async () => {
  const context = await browser.newContext();
  const page = await signIn(context, TOKENS.ines);
  const errors = watch(page);
  const api = asApi(TOKENS.ines);
  const made = await fetch(`${server.url}/api/programs`, {
    method: 'POST',
    headers: { Authorization: `Bearer ${TOKENS.ines}`, 'Content-Type': 'application/json' },
    body: JSON.stringify({ ...PROGRAM, name: 'e2e study program' }),
  });
  assert.equal(made.status, 201);
  const program = await made.json();
  await page.goto(`${server.url}/#/runs`);
  await page.waitForSelector(`form.study-form select[name=program] option[value="${program.id}"]`, { state: 'attached' });
  await page.selectOption('form.study-form select[name=program]', program.id);
  await page.fill('form.study-form input[name=learners]', '2');
  await page.selectOption('form.study-form select[name=study-expert]', 'd1');
  await page.click('form.study-form button[type=submit]');
  await page.waitForURL(/#\/runs\/[^/]+$/);
  const id = decodeURIComponent(page.url().split('/').pop());
  // The run page polls until the study is done, then shows its result.
  await page.waitForSelector('table.study-result', { timeout: 60000 });
  const run = await api(`/api/runs/${id}`);
  assert.equal(run.status, 'done');
  assert.equal(run.request.program_id, program.id);
  // Three groups × the program's two tests (baseline, post-test).
  assert.equal(await page.locator('table.study-result tbody tr').count(), 6);
  for (const g of run.study.groups) {
    const post = g.steps.find((s) => s.kind === 'post_test');
    const cell = await page.textContent(`table.study-result tr[data-group="${g.guidance}"][data-kind="post_test"] td:nth-child(4)`);
    assert.ok(cell.startsWith(`${Math.round(post.pass_rate.mean * 100)} %`), `${g.guidance}: ${cell} vs ${post.pass_rate.mean}`);
  }
  assert.equal(await page.locator('.ci-charts .ci-chart').count(), 3);
  await page.screenshot({ path: join(outDir, 'study-result.png'), fullPage: true });
  assert.deepEqual(errors, []);
  await context.close();
});
