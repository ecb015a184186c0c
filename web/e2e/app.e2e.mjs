// End-to-end: the real server, Debian's Chromium, a faked gamepad.
// Drives a session (the car moves, the wheel widget turns, guidance torque
// shows, rumble is requested), watches it live, finishes it, finds it on the
// dashboard, opens its review (plots drawn with data), checks progress, and
// launches an automated run from its page. Screenshots go to out/e2e/.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { randomUUID } from 'node:crypto';
import { join } from 'node:path';
import { DESKTOP, fakeGamepadScript, outDir, poll, useRig, watch } from './harness.mjs';

let server;
let browser;
let context;
let sessionId;

useRig((r) => ({ server, browser, context } = r), { context: DESKTOP, initScript: fakeGamepadScript });


/** Pixels of one colour (±tolerance) on a canvas: proof a series was drawn. */
async function colouredPixels(page, selector, rgb, tol = 40) {
  return page.$eval(
    selector,
    (canvas, [rgb, tol]) => {
      const c = canvas.getContext('2d');
      const d = c.getImageData(0, 0, canvas.width, canvas.height).data;
      let n = 0;
      for (let i = 0; i < d.length; i += 4) {
        if (d[i + 3] > 100 && Math.abs(d[i] - rgb[0]) <= tol && Math.abs(d[i + 1] - rgb[1]) <= tol && Math.abs(d[i + 2] - rgb[2]) <= tol) n++;
      }
      return n;
    },
    [rgb, tol],
  );
}

const setPad = (page, patch) => page.evaluate((p) => {
  if (p.axes) p.axes.forEach((v, i) => v != null && (window.__pad.axes[i] = v));
  if (p.buttons) for (const [i, v] of Object.entries(p.buttons)) window.__pad.buttons[Number(i)] = v;
}, patch);

test('drive a session with a gamepad, watch it live, finish it', async () => {
  const page = await context.newPage();
  const errors = watch(page);
  await page.goto(`${server.url}/#/drive`);
  await page.waitForSelector('select[name=course] option[value=slalom]', { state: 'attached' });

  // Calibrate the fake wheel: centre, full left (axis 0 to −1), full right; pedals through the triggers.
  await page.click('.gamepads button.calibrate');
  await page.waitForSelector('dialog.calibration[open]');
  await page.click('dialog.calibration button.next');
  await setPad(page, { axes: [-1] });
  await page.click('dialog.calibration button.next');
  await setPad(page, { axes: [1] });
  await page.click('dialog.calibration button.next');
  await setPad(page, { axes: [0] });
  await page.click('dialog.calibration button.skip');
  await page.click('dialog.calibration button.skip');
  await page.waitForSelector('dialog.calibration', { state: 'detached' });
  assert.match(await page.textContent('.gamepads'), /calibrated/);

  await page.fill('input[name=trainee]', 'e2e-ana');
  await page.selectOption('select[name=guidance]', 'fixed');
  await page.selectOption('select[name=speed]', 'pedals');
  // A synthetic expert gives θd: the shipped CNN is unstable in closed loop (models/README.md).
  await page.selectOption('select[name=expert]', 'd1');
  await page.click('form button[type=submit]');
  await page.waitForURL(/#\/drive\/[^/]+$/);
  sessionId = decodeURIComponent(page.url().split('/').pop());
  await page.waitForSelector('.conn.open');

  const x0 = Number(await page.getAttribute('canvas.scene', 'data-car-x') ?? 0);
  await page.click('button[data-command=start]');
  await poll(async () => (await page.getAttribute('main', 'data-session-state')) === 'running', { what: 'running state' });

  // Throttle on the right trigger, then steer left on the wheel.
  await setPad(page, { buttons: { 7: 0.7 } });
  await page.waitForTimeout(1500);
  await setPad(page, { axes: [-0.35] });
  assert.equal((await page.textContent('[data-k=source]')).trim(), 'gamepad');

  // A viewer sees the same session live.
  const viewer = await context.newPage();
  const viewerErrors = watch(viewer);
  await viewer.goto(`${server.url}/#/live/${sessionId}`);
  await viewer.waitForSelector('.conn.open');
  await poll(async () => Math.abs(Number(await viewer.getAttribute('.wheel-canvas', 'data-wheel-deg'))) > 2, { what: 'the viewer\'s wheel to turn' });
  await viewer.screenshot({ path: join(outDir, 'live.png') });
  // The driver's tab back in front (a browser throttles timers and drawing in background tabs).
  await page.bringToFront();

  // The wheel widget turns, torque shows, the car moves, rumble is requested.
  const wheelDeg = await poll(async () => {
    const v = Number(await page.getAttribute('.wheel-canvas', 'data-wheel-deg'));
    return Math.abs(v) > 5 ? v : null;
  }, { what: 'the wheel widget to turn' });
  assert.ok(wheelDeg > 5, `steering left turns the wheel left (positive), got ${wheelDeg}°`);
  const torque = await poll(async () => {
    const v = Number(await page.getAttribute('.wheel-canvas', 'data-torque-nm'));
    return Math.abs(v) > 0.05 ? v : null;
  }, { what: 'guidance torque' });
  assert.ok(Math.abs(torque) <= 3.0001, `torque within the 3 N·m envelope: ${torque}`);
  await page.waitForTimeout(1500);
  const x1 = Number(await page.getAttribute('canvas.scene', 'data-car-x'));
  assert.ok(x1 > x0 + 5, `the car moved forward: x ${x0} → ${x1}`);
  const speed = Number(await page.textContent('[data-k=speed]'));
  assert.ok(speed > 5, `the HUD shows speed, got ${speed} km/h`);
  const effects = await page.evaluate(() => window.__pad.effects);
  assert.ok(effects.length > 0, 'rumble requested');
  assert.ok(effects.every((e) => e.type === 'dual-rumble' && e.strongMagnitude > 0 && e.strongMagnitude <= 1));
  const maxRumble = Math.max(...effects.map((e) => e.strongMagnitude));
  assert.ok(maxRumble > 0.02, `rumble grows with torque: max ${maxRumble}`);

  // Drawn at the display rate, with new (interpolated) poses between the 30 Hz frames
  // (the driver's tab in front: a browser throttles drawing in background tabs).
  await page.bringToFront();
  await page.waitForTimeout(2100);
  const fps = Number(await page.getAttribute('canvas.scene', 'data-fps'));
  const poses = Number(await page.getAttribute('canvas.scene', 'data-poses-per-s'));
  console.log(`drive page: ${fps} frames/s, ${poses} distinct poses/s`);
  assert.ok(fps >= 20, `drawn at the display rate: ${fps} fps`);
  assert.ok(poses >= 0.8 * fps, `every drawn frame shows a new, interpolated pose: ${poses}/s at ${fps} fps`);

  // Scene and wheel are drawn (not blank): the blue car and the amber top mark.
  assert.ok((await colouredPixels(page, 'canvas.scene', [31, 111, 235], 20)) > 200, 'car drawn');
  assert.ok((await colouredPixels(page, '.wheel-canvas', [240, 180, 41], 20)) > 50, 'wheel drawn');

  // Reset: back to the start line, waiting for Start (the recording goes on).
  await setPad(page, { axes: [0], buttons: { 7: 0 } });
  await page.click('button[data-command=reset]');
  await poll(async () => (await page.getAttribute('main', 'data-session-state')) === 'created', { what: 'the reset' });
  await page.click('button[data-command=start]');
  await poll(async () => Number(await page.getAttribute('canvas.scene', 'data-car-x')) < 5, { what: 'the car back at the start line' });

  // Now let go of the wheel (H) and keep the throttle: the guidance torque
  // alone steers the car towards the expert's angle, the paper's autopilot
  // setting; the view follows it into the first cone set.
  // (Centre the stick first: moving it puts the hands back on the wheel.)
  await setPad(page, { axes: [0] });
  await page.waitForTimeout(200);
  await page.keyboard.press('KeyH');
  await poll(async () => (await page.textContent('[data-k=source]')).trim() === 'hands off', { what: 'hands off' });
  await poll(async () => (await page.textContent('[data-k=hand]')) === 'off', { what: 'the server to see the hands off' });
  const readout = () => page.evaluate(() => ({
    speed: Number(document.querySelector('[data-k=speed]')?.textContent),
    x: Number(document.querySelector('canvas.scene')?.getAttribute('data-car-x')),
  }));
  let shot = false;
  const t0 = Date.now();
  for (;;) {
    const r = await readout();
    await setPad(page, { buttons: { 7: r.speed < 35 ? 0.6 : 0.1 } });
    if (!shot && r.x >= 68) {
      await page.screenshot({ path: join(outDir, 'drive.png') });
      shot = true;
    }
    if (r.x >= 110 || Date.now() - t0 > 40000) break;
    await page.waitForTimeout(100);
  }
  assert.ok(shot, 'the car reached the first cone set');

  // Finish: the summary with a score and a link to the review.
  await setPad(page, { buttons: { 7: 0 } });
  await page.click('button[data-command=finish]');
  await page.waitForSelector('dialog.summary[open]', { timeout: 15000 });
  const score = Number(await page.getAttribute('dialog.summary', 'data-score'));
  assert.ok(score >= 0 && score <= 100, `score ${score}`);
  assert.equal(await page.getAttribute('dialog.summary a.review-link', 'href'), `#/sessions/${sessionId}`);
  await page.screenshot({ path: join(outDir, 'summary.png') });
  await poll(async () => /finished/.test(await viewer.textContent('.controls')), { what: 'the viewer to see the end' });
  await viewer.close();
  assert.deepEqual([...errors, ...viewerErrors], []);
  await page.close();
});

test('the finished session is on the dashboard and its review plots data', async () => {
  assert.ok(sessionId, 'needs the driven session');
  const page = await context.newPage();
  const errors = watch(page);
  await page.goto(`${server.url}/#/sessions`);
  const row = `tr[data-session="${sessionId}"]`;
  await page.waitForSelector(row);
  assert.match(await page.textContent(row), /e2e-ana/);
  assert.match(await page.textContent(row), /finished/);
  // Filters: by trainee keeps it, another mode hides it.
  await page.fill('input[name=trainee]', 'e2e-ana');
  await page.click('form button[type=submit]');
  await page.waitForSelector(row);
  await page.selectOption('select[name=mode]', 'autopilot');
  await page.waitForSelector(row, { state: 'detached' });
  await page.selectOption('select[name=mode]', '');
  await page.waitForSelector(row);

  // The MCAP download is a real file starting with the MCAP magic.
  const href = await page.getAttribute(`${row} a[download]`, 'href');
  const bytes = new Uint8Array(await (await fetch(new URL(href, server.url))).arrayBuffer());
  assert.deepEqual([...bytes.slice(0, 5)], [0x89, 0x4d, 0x43, 0x41, 0x50], 'MCAP magic');

  await page.click(`${row} a.review`);
  await page.waitForURL(new RegExp(`#/sessions/${sessionId}$`));
  await poll(async () => (await page.getAttribute('main', 'data-plots')) === '5', { what: 'five charts' });
  for (const cls of ['path', 'steer', 'speed', 'torque']) {
    const n = Number(await page.getAttribute(`.plot.${cls}`, 'data-points'));
    assert.ok(n > 30, `${cls} chart has data: ${n} points`);
  }
  await page.waitForTimeout(300);
  assert.ok((await colouredPixels(page, '.plot.path canvas', [88, 166, 255], 30)) > 50, 'path drawn');
  assert.ok((await colouredPixels(page, '.plot.steer canvas', [88, 166, 255], 30)) > 50, 'driver angle drawn');
  assert.ok((await colouredPixels(page, '.plot.steer canvas', [63, 185, 80], 30)) > 30, 'expert angle drawn');
  assert.ok((await colouredPixels(page, '.plot.speed canvas', [240, 180, 41], 30)) > 50, 'speed drawn');
  assert.ok((await colouredPixels(page, '.plot.torque canvas', [255, 123, 114], 30)) > 30, 'torque drawn');
  assert.match(await page.textContent('table.metrics'), /cones hit/);
  assert.equal(await page.getAttribute('.plot.path', 'data-series'), '3', "one path per attempt (a reset), and the expert's");
  const eventsText = await page.textContent('table.events');
  assert.match(eventsText, /\d+\.\d\dreset/, 'the reset is on the timeline');
  assert.match(eventsText, /start/, 'the start command is listed');
  assert.match(eventsText, /finish/, 'the finish command is listed');
  await page.screenshot({ path: join(outDir, 'review.png'), fullPage: true });

  // Progress of the trainee across sessions.
  await page.click('a[href^="#/progress/"]');
  await page.waitForSelector('.plot.progress canvas');
  assert.match(await page.textContent('table.progress-table'), /review/);
  await page.screenshot({ path: join(outDir, 'progress.png') });

  // Errors are shown in words: an unknown session.
  const unknown = randomUUID();
  await page.goto(`${server.url}/#/sessions/${unknown}`);
  const err = await page.waitForSelector('.error');
  assert.match(await err.textContent(), new RegExp(`Could not load session ${unknown}: \\w+`));
  await page.goto(`${server.url}/#/sessions/not-an-id`);
  await page.waitForFunction(() => /not-an-id/.test(document.querySelector('.error')?.textContent ?? ''));
  assert.deepEqual(errors.filter((e) => !/status of (400|404)/.test(e)), []);
  await page.close();
});

test('launch an automated run from the page and see its result', async () => {
  const page = await context.newPage();
  const errors = watch(page);
  await page.goto(`${server.url}/#/runs`);
  await page.waitForSelector('select[name=course] option[value=slalom]', { state: 'attached' });
  await page.fill('input[name=trials]', '2');
  await page.selectOption('select[name=mode]', 'autopilot');
  await page.selectOption('select[name=expert]', 'd1');
  await page.click('form button[type=submit]');
  await page.waitForURL(/#\/runs\/[^/]+$/);
  await poll(async () => (await page.getAttribute('main', 'data-run-status')) === 'done', { timeoutMs: 120000, intervalMs: 500, what: 'the run to finish' });
  // The page shows what the API reports, trial by trial.
  const runId = decodeURIComponent(page.url().split('/').pop());
  const run = await (await fetch(`${server.url}/api/runs/${runId}`)).json();
  assert.equal(run.status, 'done');
  assert.equal(run.trials.length, 2);
  const rows = await page.$$('table.trials tbody tr');
  assert.equal(rows.length, 2);
  for (const [i, r] of rows.entries()) {
    const t = run.trials[i];
    const cells = await r.$$eval('td', (tds) => tds.map((td) => td.textContent));
    assert.equal(cells[1], t.completed ? 'yes' : 'no', `trial ${i} completed: ${cells.join(' | ')}`);
    assert.equal(cells[2], String(t.cones_hit), `trial ${i} cones`);
    assert.equal(cells[3], t.duration_s.toFixed(1), `trial ${i} duration`);
    assert.equal(await r.$eval('a[href^="#/sessions/"]', (a) => a.getAttribute('href')), `#/sessions/${t.session_id}`);
  }
  assert.match(await page.textContent('table.run-summary'), new RegExp(`success rate.*${(run.summary.success_rate * 100).toFixed(1)} %`));
  await page.screenshot({ path: join(outDir, 'runs.png'), fullPage: true });

  // The trials count in their trainee's progress, one point per session.
  const trial = await (await fetch(`${server.url}/api/sessions/${run.trials[0].session_id}`)).json();
  await page.goto(`${server.url}/#/progress/${encodeURIComponent(trial.trainee)}`);
  await page.waitForSelector('.plot.progress canvas');
  assert.ok(Number(await page.getAttribute('.plot.progress', 'data-points')) >= 2);
  assert.ok((await page.$$('table.progress-table tbody tr')).length >= 2);
  await page.screenshot({ path: join(outDir, 'progress-runs.png') });
  await page.goBack();
  // The trial's session opens in the review.
  await page.click('table.trials tbody tr a[href^="#/sessions/"]');
  await poll(async () => (await page.getAttribute('main', 'data-plots')) === '5', { what: 'trial review charts' });
  assert.deepEqual(errors, []);
  await page.close();
});
