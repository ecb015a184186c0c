// End-to-end, assisted driving (issue 13): a run driven hands off (H) is
// named assisted in the end dialog and in the sessions list (badge and the
// API's `assisted` filter), and on Progress it is drawn apart (hollow
// markers, listed as assisted) and is never the best run. Also: a live
// session's row in the list is one line high.
//
// Three runs at a constant 60 km/h with the synthetic expert d1, each
// ending by itself at the finish line:
// 1. slalom, fixed guidance, hands off: guidance drives, the run passes
//    with a high score, and is still not the best of its series;
// 2. ISO 3888-2, guidance off, hands off: assisted (hands-off time);
// 3. ISO 3888-2, guidance off, hands on: the trainee's own run.
// Runs 2 and 3 are one series (course · guidance · speed band); run 2 is
// first, so a best chosen by score with the earliest of equals winning
// would pick it if assisted runs were not left out.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { join } from 'node:path';
import { outDir, poll, useRig, watch } from './harness.mjs';

const TRAINEE = 'e2e-hana';
let server;
let browser;

useRig((r) => ({ server, browser } = r));


const api = async (path) => {
  const r = await fetch(`${server.url}${path}`);
  const text = await r.text();
  assert.equal(r.status, 200, `${path}: ${text}`);
  return JSON.parse(text);
};

/** Sets up a run on the drive page and drives it to the end dialog; returns the session id. */
async function driveRun(page, { course, guidance, handsOff }) {
  await page.goto(`${server.url}/#/drive`);
  await page.waitForSelector(`select[name=course] option[value="${course}"]`, { state: 'attached' });
  await page.fill('input[name=trainee]', TRAINEE);
  await page.selectOption('select[name=course]', course);
  await page.selectOption('select[name=guidance]', guidance);
  await page.selectOption('select[name=speed]', 'constant');
  await page.fill('input[name=kmh]', '60');
  await page.selectOption('select[name=expert]', 'd1');
  await page.click('form button[type=submit]');
  await page.waitForURL(/#\/drive\/[^/]+$/);
  const id = decodeURIComponent(page.url().split('/').pop());
  await page.waitForSelector('.conn.open');
  if (handsOff) {
    await page.keyboard.press('KeyH');
    assert.equal(await page.isChecked('input[name=hands_off]'), true);
  }
  await page.click('button[data-command=start]');
  // The run ends by itself at the finish line.
  await page.waitForSelector('dialog.summary[open]', { timeout: 40000 });
  return id;
}

test('a hands-off run is assisted in the end dialog, the sessions list and on Progress, and never the best', async () => {
  const context = await browser.newContext({ viewport: { width: 1400, height: 900 } });
  const page = await context.newPage();
  const errors = watch(page);

  // 1. Slalom with guidance, hands off the whole run: guidance drives.
  const guided = await driveRun(page, { course: 'slalom', guidance: 'fixed', handsOff: true });
  assert.equal(await page.getAttribute('dialog.summary', 'data-assisted'), 'true');
  await page.waitForSelector('dialog.summary .badge.assisted');
  const dialog = await page.textContent('dialog.summary');
  assert.match(dialog, /hands off\s*\d+\.\d s/, `hands-off time shown: ${dialog}`);
  assert.match(dialog, /guidance share of the steering work\s*\d+ %/);
  assert.match(await page.textContent('dialog.summary .verdict'), /^(PASS|FAIL)$/);
  const guidedView = await api(`/api/sessions/${guided}`);
  assert.equal(guidedView.summary.assistance.assisted, true);
  assert.ok(guidedView.summary.assistance.hands_off_s > 2, `hands off ${guidedView.summary.assistance.hands_off_s} s`);
  assert.equal(await page.getAttribute('dialog.summary', 'data-score'), String(guidedView.summary.score), 'the server\'s score');
  await page.screenshot({ path: join(outDir, 'summary-assisted.png') });

  // 2. The lane change without guidance, hands off: assisted too.
  const helped = await driveRun(page, { course: 'iso3888-2', guidance: 'off', handsOff: true });
  assert.equal(await page.getAttribute('dialog.summary', 'data-assisted'), 'true');
  const helpedView = await api(`/api/sessions/${helped}`);
  assert.equal(helpedView.summary.assistance.assisted, true);

  // 3. Hands on: the trainee's own run.
  const own = await driveRun(page, { course: 'iso3888-2', guidance: 'off', handsOff: false });
  assert.equal(await page.getAttribute('dialog.summary', 'data-assisted'), 'false');
  assert.equal(await page.$('dialog.summary .badge.assisted'), null);
  const ownView = await api(`/api/sessions/${own}`);
  assert.equal(ownView.summary.assistance.assisted, false);
  console.log(`scores: guided hands-off slalom ${guidedView.summary.score}, hands-off lane change ${helpedView.summary.score}, own lane change ${ownView.summary.score}`);

  // A live session's row is one line high (its "drive" link once took the drive page's 812 px grid).
  const live = await fetch(`${server.url}/api/sessions`, { method: 'POST', headers: { 'Content-Type': 'application/json' }, body: JSON.stringify({ mode: 'trainee', trainee: 'e2e-live', course: 'slalom' }) });
  assert.equal(live.status, 201);
  const liveId = (await live.json()).id;
  await page.goto(`${server.url}/#/sessions`);
  await page.waitForSelector(`tr[data-session="${liveId}"] a.drive-link`);
  const liveRow = await page.$eval(`tr[data-session="${liveId}"]`, (tr) => tr.getBoundingClientRect().height);
  assert.ok(liveRow < 60, `live row height ${liveRow} px`);

  // Sessions list: the assisted column, and the API's filter.
  await page.goto(`${server.url}/#/sessions?trainee=${TRAINEE}`);
  await page.waitForSelector(`tr[data-session="${helped}"] .badge.assisted`);
  assert.equal(await page.getAttribute(`tr[data-session="${own}"]`, 'data-assisted'), 'no');
  assert.match(await page.textContent(`tr[data-session="${helped}"] td.course`), /iso3888-2/);
  assert.match(await page.textContent(`tr[data-session="${helped}"] td.guidance`), /off/);
  assert.match(await page.textContent(`tr[data-session="${own}"] td.verdict-cell`), /pass|fail/);
  await page.screenshot({ path: join(outDir, 'sessions-assisted.png') });
  await page.selectOption('select[name=assisted]', 'true');
  await page.waitForSelector(`tr[data-session="${own}"]`, { state: 'detached' });
  assert.ok(await page.$(`tr[data-session="${helped}"]`), 'the assisted run stays under "assisted"');
  await page.selectOption('select[name=assisted]', 'false');
  await page.waitForSelector(`tr[data-session="${helped}"]`, { state: 'detached' });
  await page.waitForSelector(`tr[data-session="${own}"]`);
  await page.selectOption('select[name=assisted]', '');
  // Course, guidance and verdict filters, also applied by the API.
  const listed = () => page.$$eval('table.sessions tbody tr[data-session]', (rows) => rows.map((r) => r.getAttribute('data-session')).sort().join(' '));
  const expect = (ids) => poll(async () => (await listed()) === [...ids].sort().join(' '), { what: `rows ${ids.join(' ')}` });
  await page.selectOption('select[name=course]', 'slalom');
  await expect([guided]);
  await page.selectOption('select[name=course]', '');
  await page.selectOption('select[name=guidance]', 'off');
  await expect([helped, own]);
  await page.selectOption('select[name=guidance]', '');
  const views = [guidedView, helpedView, ownView];
  await page.selectOption('select[name=passed]', 'false');
  await expect(views.filter((v) => !v.summary.verdict.passed).map((v) => v.id));
  await page.selectOption('select[name=passed]', 'true');
  await expect(views.filter((v) => v.summary.verdict.passed).map((v) => v.id));
  await page.selectOption('select[name=passed]', '');
  await expect([guided, helped, own]);

  // Progress: two series; the assisted runs apart and never the best.
  const progress = await api(`/api/progress?trainee=${TRAINEE}`);
  const key = (s) => `${s.course}|${s.guidance}|${s.speed_band}`;
  assert.equal(progress.series.length, 2, JSON.stringify(progress.series.map(key)));
  const slalom = progress.series.find((s) => s.course === 'slalom');
  const lane = progress.series.find((s) => s.course === 'iso3888-2');
  assert.equal(slalom.best_session_id ?? null, null, 'a series of assisted runs has no best, whatever they scored');
  assert.equal(lane.best_session_id, own, 'the best run is the unassisted one');
  await page.goto(`${server.url}/#/progress/${TRAINEE}`);
  await page.waitForSelector('.plot.progress canvas');
  const slalomPlot = `.plot.progress[data-series="${key(slalom)}"]`;
  const lanePlot = `.plot.progress[data-series="${key(lane)}"]`;
  assert.match(await page.textContent(`${slalomPlot} h3`), /slalom · guidance fixed · \S+ km\/h/);
  assert.match(await page.textContent(`${lanePlot} h3`), /iso3888-2 · guidance off · \S+ km\/h/);
  assert.equal(await page.getAttribute(slalomPlot, 'data-assisted'), '1');
  assert.equal(await page.getAttribute(slalomPlot, 'data-best'), '');
  assert.equal(await page.getAttribute(lanePlot, 'data-points'), '2');
  assert.equal(await page.getAttribute(lanePlot, 'data-assisted'), '1');
  assert.equal(await page.getAttribute(lanePlot, 'data-best'), own);
  for (const id of [guided, helped]) {
    const row = `table.progress-table tr[data-session="${id}"]`;
    assert.match(await page.getAttribute(row, 'class'), /assisted/);
    assert.ok(await page.$(`${row} .badge.assisted`), 'listed as assisted');
    assert.equal(await page.$(`${row} .badge.best`), null, 'an assisted run is not marked best');
  }
  assert.ok(await page.$(`table.progress-table tr[data-session="${own}"] .badge.best`), 'the own run is marked best');
  assert.equal((await page.$$('table.progress-table .badge.best')).length, 1, 'one best run in all');
  await page.screenshot({ path: join(outDir, 'progress-assisted.png'), fullPage: true });

  assert.deepEqual(errors, []);
  await context.close();
});
