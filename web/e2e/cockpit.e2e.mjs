// End-to-end, the trainee's cockpit and the instructor's replay (issue 14):
// 1. the driver's-eye view: switched with V and remembered across a reload;
//    drawn with the mirror, the speedometer and the expert's ghost; its
//    frame rate measured over 5 s of driving (written to out/e2e/fps.json);
//    keyboard steering holds its angle when the key is let go, C centres;
//    the wheel legend names both pull directions in their colours;
// 2. the review of that run (guidance off, driven straight into the
//    cones: a messy run): five charts with the heading plot and the
//    expert's path, the torque axis at ± τ_max, every event at a tick's
//    time, labels that do not pile up (markers kept, tooltips), and the
//    replay: play, pause, 4×, scrub, cursors on the charts, the car on the
//    path chart. Screenshots: drivers-eye.png, replay.png.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { writeFileSync } from 'node:fs';
import { join } from 'node:path';
import { DESKTOP, outDir, poll, useRig, watch } from './harness.mjs';

/** How long the frame rate is measured, ms (the brief asks for at least 5 s). */
const FPS_WINDOW_MS = 5000;
/** Software WebGL in headless Chromium must still draw more than this, frames/s. */
const MIN_FPS = 10;

let server;
let browser;
let context;
let sessionId;

useRig((r) => ({ server, browser, context } = r), { context: DESKTOP });


/** Pixels of the driver's-eye canvas by kind, read right after the app drew a frame. */
const eyePixels = (page) => page.evaluate(() => new Promise((done) => requestAnimationFrame(() => {
  const gl = document.querySelector('canvas.drivers-eye');
  const c = document.createElement('canvas');
  c.width = gl.width;
  c.height = gl.height;
  const x = c.getContext('2d');
  x.drawImage(gl, 0, 0);
  const d = x.getImageData(0, 0, c.width, c.height).data;
  const n = { total: c.width * c.height, sky: 0, road: 0, grass: 0, cone: 0, body: 0 };
  for (let i = 0; i < d.length; i += 4) {
    const [r, g, b] = [d[i], d[i + 1], d[i + 2]];
    const low = i / 4 / c.width > c.height * 0.55; // the bonnet is low in the view, the sky high
    if (low && b > 150 && b > r + 80) n.body++;
    else if (b > 150 && b > r + 20 && g > 120) n.sky++;
    else if (Math.abs(r - 85) < 20 && Math.abs(g - 88) < 20 && Math.abs(b - 93) < 20) n.road++;
    else if (g > r + 15 && g > b + 25 && g < 170) n.grass++;
    else if (r > 180 && g > 80 && g < 170 && b < 60) n.cone++;
  }
  done(n);
})));

const hand = async (page) => Number(await page.textContent('[data-k=hand]'));

test("the driver's-eye view: switched and remembered, mirror, dial, ghost, measured frame rate; keyboard steering holds", async () => {
  const page = await context.newPage();
  const errors = watch(page);
  // three.js (the driver's-eye chunk) is fetched only when that view is shown.
  const eyeChunks = [];
  page.on('request', (r) => { if (/\/assets\/drivers-eye-[^/]*\.js$/.test(r.url())) eyeChunks.push(r.url()); });
  await page.goto(`${server.url}/#/sessions`);
  await page.waitForSelector('table, .empty, main');
  await page.goto(`${server.url}/#/drive`);
  await page.waitForSelector('select[name=course] option[value=slalom]', { state: 'attached' });
  assert.deepEqual(eyeChunks, [], 'no three.js on the sessions list or the session form');
  await page.fill('input[name=trainee]', 'e2e-eye');
  await page.selectOption('select[name=guidance]', 'off');
  await page.selectOption('select[name=speed]', 'constant');
  await page.fill('input[name=kmh]', '40');
  await page.selectOption('select[name=expert]', 'd1');
  await page.click('form button[type=submit]');
  await page.waitForURL(/#\/drive\/[^/]+$/);
  sessionId = decodeURIComponent(page.url().split('/').pop());
  await page.waitForSelector('.conn.open');

  // The legend shows both pull directions, in the colours the wheel draws them with.
  const legend = await page.$$eval('.legend .legend-item', (els) => els.map((e) => [e.textContent.trim(), e.dataset.color]));
  assert.deepEqual(legend.filter(([t]) => t.startsWith('pull')), [['pull left', '#ff7b72'], ['pull right', '#d2a8ff']]);

  // Top-down by default; V switches to the driver's eye, and the choice outlives a reload.
  assert.equal(await page.getAttribute('.scene-wrap', 'data-view'), 'top');
  assert.deepEqual(eyeChunks, [], 'no three.js in the top-down view');
  await page.keyboard.press('KeyV');
  await poll(async () => (await page.getAttribute('.scene-wrap', 'data-view')) === 'eye', { what: "the driver's-eye view" });
  assert.equal(await page.evaluate(() => localStorage.getItem('drivecoach.view')), 'eye');
  assert.equal(eyeChunks.length, 1, 'the driver\'s-eye chunk loads once it is shown');
  await page.reload();
  await page.waitForSelector('.conn.open');
  await poll(async () => (await page.getAttribute('.scene-wrap', 'data-view')) === 'eye', { what: "the driver's-eye view after a reload" });
  assert.equal(await page.isVisible('canvas.scene'), false, 'the map is hidden');
  assert.equal(await page.isVisible('svg.speedometer'), true, 'the speedometer shows');

  // The expert's ghost on the road (G), from the server's expert path.
  await page.keyboard.press('KeyG');
  await poll(async () => page.isChecked('input[name=ghost]'), { what: 'the ghost on' });

  await page.click('button[data-command=start]');
  await poll(async () => (await page.getAttribute('main', 'data-session-state')) === 'running', { what: 'running' });

  // The frame rate: frames the view drew over 5 s of driving.
  const frames = () => page.evaluate(() => ({ n: Number(document.querySelector('canvas.drivers-eye')?.dataset.frames ?? 0), t: performance.now() }));
  await page.waitForTimeout(300);
  const a = await frames();
  await page.waitForTimeout(FPS_WINDOW_MS);
  const b = await frames();
  const fps = (b.n - a.n) / ((b.t - a.t) / 1000);
  const probe = await page.evaluate(() => {
    const gl = document.createElement('canvas').getContext('webgl2');
    const ext = gl?.getExtension('WEBGL_debug_renderer_info');
    const eye = document.querySelector('canvas.drivers-eye');
    return { renderer: ext ? gl.getParameter(ext.UNMASKED_RENDERER_WEBGL) : null, canvas_css_px: [eye.clientWidth, eye.clientHeight], render_scale: Number(eye.dataset.renderScale) };
  });
  const report = { fps: Math.round(fps * 10) / 10, frames: b.n - a.n, window_s: Math.round((b.t - a.t)) / 1000, ...probe, browser: browser.version(), headless: true, chromium_flags_added: [] };
  writeFileSync(join(outDir, 'fps.json'), JSON.stringify(report, null, 2) + '\n');
  console.log(`driver's-eye view: ${report.fps} frames/s over ${report.window_s} s at ${probe.canvas_css_px.join('×')} CSS px, render scale ${probe.render_scale}, ${probe.renderer}`);
  assert.ok(fps > MIN_FPS, `the driver's-eye view renders: ${fps.toFixed(1)} fps`);
  const speedKmh = Number(await page.getAttribute('svg.speedometer', 'data-kmh'));
  assert.ok(Math.abs(speedKmh - 40) < 3, `the dial shows the cruise speed: ${speedKmh} km/h`);

  // What is drawn: sky, road, grass, the bonnet, and the cones ahead.
  const px = await eyePixels(page);
  assert.ok(px.sky > px.total * 0.15, `sky: ${JSON.stringify(px)}`);
  assert.ok(px.road > px.total * 0.05, `road: ${JSON.stringify(px)}`);
  assert.ok(px.grass > px.total * 0.03, `grass: ${JSON.stringify(px)}`);
  assert.ok(px.body > px.total * 0.01, `bonnet: ${JSON.stringify(px)}`);
  assert.ok(px.cone > 30, `cones: ${JSON.stringify(px)}`);
  await page.screenshot({ path: join(outDir, 'drivers-eye.png') });

  // Keyboard steering: hold ← a moment, let go — the hand stays turned; C centres it.
  // (The hand is read from the server's frames, as the driver sees it.)
  const state = async () => ({ hand: await page.textContent('[data-k=hand]'), session: await page.getAttribute('main', 'data-session-state'), source: (await page.textContent('[data-k=source]')).trim() });
  try {
    await page.keyboard.down('ArrowLeft');
    await page.waitForTimeout(400);
    await page.keyboard.up('ArrowLeft');
    const held = await poll(async () => {
      const v = await hand(page);
      return v > 20 ? v : null;
    }, { what: `the hand to turn left from the keyboard (${JSON.stringify(await state())})` });
    await page.waitForTimeout(700);
    const later = await hand(page);
    assert.ok(later > held - 12 && later > 20, `the hand holds its angle after the key is let go: ${held}° then ${later}°`);
    await page.keyboard.down('KeyC');
    await poll(async () => Math.abs(await hand(page)) < 1, { what: 'C to centre the hand' });
    await page.keyboard.up('KeyC');
  } finally {
    // The review test needs the run finished, whatever happened here.
    await page.click('button[data-command=finish]');
    await page.waitForSelector('dialog.summary[open]', { timeout: 15000 });
  }
  assert.deepEqual(errors, []);
  await page.close();
});

test('the review: replay with cursors, heading and expert path, torque axis at ± τ_max, events at tick times, readable labels', async () => {
  assert.ok(sessionId, 'the first test drove a session');
  const page = await context.newPage();
  const errors = watch(page);
  await page.goto(`${server.url}/#/sessions/${sessionId}`);
  await poll(async () => (await page.getAttribute('main', 'data-plots')) === '5', { what: 'five charts' });
  const info = await (await fetch(`${server.url}/api/sessions/${sessionId}`)).json();
  const trace = await (await fetch(`${server.url}/api/sessions/${sessionId}/trace`)).json();

  // Heading along the course and the expert's path (path and heading charts).
  assert.ok(Number(await page.getAttribute('.plot.heading', 'data-points')) > 30, 'heading plotted');
  assert.equal(await page.getAttribute('.plot.path', 'data-expert'), 'true');
  assert.equal(await page.getAttribute('.plot.path', 'data-series'), '2', 'the driver and the expert');
  assert.equal(await page.getAttribute('.plot.heading', 'data-series'), '2');

  // Guidance off: the torque axis is ± τ_max (not 0–100).
  const tauMax = info.settings.guidance.envelope?.torque_max_nm ?? 3;
  const [lo, hi] = (await page.getAttribute('.plot.torque', 'data-y-scale')).split(',').map(Number);
  assert.ok(Math.abs(hi - tauMax * 1.05) < 0.01 && Math.abs(lo + tauMax * 1.05) < 0.01, `torque axis ${lo}…${hi} for τ_max ${tauMax}`);

  // Every event at a tick's time: no "between ticks", the start at the first tick.
  const rows = await page.$$eval('table.events tbody tr', (trs) => trs.map((tr) => [...tr.children].map((td) => td.textContent)));
  assert.ok(rows.length >= 3, `events listed: ${rows.length}`);
  assert.ok(rows.every(([t]) => /^\d+\.\d\d(–\d+\.\d\d)?$/.test(t)), `every event has a time: ${JSON.stringify(rows.slice(0, 8))}`);
  assert.deepEqual(rows.find(([, e]) => e === 'start'), ['0.00', 'start']);
  assert.ok(rows.some(([, e]) => e === 'finish'));

  // A messy run (straight into the cones): every event a marker, labels never more than the rows hold.
  const hits = trace.events.filter((e) => e.kind === 'cone_hit').length;
  assert.ok(hits >= 2, `the run hit cones: ${hits}`);
  const m = await page.$eval('.plot.steer .uplot', (el) => ({ markers: Number(el.dataset.markers), labels: Number(el.dataset.labels), left: Number(el.dataset.labelsLeftOut) }));
  assert.equal(m.markers, trace.events.length, 'every event is a marker');
  assert.equal(m.labels + m.left, m.markers);
  // Hovering a marker names it in a tooltip.
  await page.$eval('.plot.steer', (el) => el.scrollIntoView({ block: 'center' }));
  const over = await (await page.$('.plot.steer .u-over')).boundingBox();
  let tip = null;
  for (let x = over.x + 2; x < over.x + over.width && !tip; x += 4) {
    await page.mouse.move(x, over.y + over.height / 2);
    if (await page.isVisible('.plot.steer .event-tip')) tip = await page.textContent('.plot.steer .event-tip');
  }
  assert.match(tip ?? '', /\d\.\d\d s · /, 'a tooltip names the events under the cursor');
  await page.mouse.move(0, 0);
  await page.evaluate(() => window.scrollTo(0, 0));

  // The replay: play, pause, 4×, scrub; the car on the path chart, a cursor on the others.
  const replay = '.replay';
  /** Plays for `ms` at the rate chosen; returns how far the replay moved and the wall time the test saw pass, s. */
  const playFor = async (ms) => {
    const t0 = Number(await page.getAttribute(replay, 'data-t'));
    const w0 = Date.now();
    await page.click('.replay button[data-replay=play]');
    await page.waitForTimeout(ms);
    await page.click('.replay button[data-replay=pause]');
    const wall = (Date.now() - w0) / 1000;
    return { moved: Number(await page.getAttribute(replay, 'data-t')) - t0, wall };
  };
  const p1 = await playFor(800);
  assert.ok(p1.moved > 0.5 && p1.moved <= p1.wall + 0.1, `1× playback moved ${p1.moved} s in ${p1.wall} s`);
  await page.selectOption('select[name=replay_rate]', '4');
  const p4 = await playFor(500);
  assert.ok(p4.moved > 4 * 0.5 * 0.7 && p4.moved <= 4 * p4.wall + 0.2, `4× playback moved ${p4.moved} s in ${p4.wall} s`);
  // Scrub to the middle.
  const end = Number(await page.getAttribute('input[name=replay_t]', 'max'));
  await page.$eval('input[name=replay_t]', (el, v) => {
    el.value = String(v);
    el.dispatchEvent(new Event('input', { bubbles: true }));
  }, end / 2);
  await poll(async () => Math.abs(Number(await page.getAttribute(replay, 'data-t')) - end / 2) < 0.05, { what: 'the scrubbed time' });
  const carX = Number(await page.getAttribute(replay, 'data-car-x'));
  assert.ok(carX > 5, `the car is along the course at mid-replay: x ${carX}`);
  assert.equal(Number(await page.getAttribute('.plot.path .uplot', 'data-cursor-x')).toFixed(1), carX.toFixed(1), 'the path chart cursor is at the car');
  assert.equal(Number(await page.getAttribute('.plot.speed .uplot', 'data-cursor-x')).toFixed(1), (end / 2).toFixed(1), 'the time charts cursor is at the replay time');
  assert.equal(await page.isVisible('.plot.path .replay-car'), true, 'the car is on the path chart');
  // The replay shows the remembered driver's-eye view; V switches it to the map.
  await poll(async () => (await page.getAttribute('.replay .scene-wrap', 'data-view')) === 'eye', { what: "the replay's driver's-eye view" });
  await page.$eval('.replay', (el) => el.scrollIntoView({ block: 'start' }));
  await page.waitForTimeout(500);
  await page.screenshot({ path: join(outDir, 'replay.png') });
  await page.keyboard.press('KeyV');
  await poll(async () => (await page.getAttribute('.replay .scene-wrap', 'data-view')) === 'top', { what: "the replay's map" });
  assert.deepEqual(errors, []);
  await page.close();
});

test("outside the CNN's trained speeds the HUD says so, and the review lists it", async () => {
  const page = await context.newPage();
  const errors = watch(page);
  await page.goto(`${server.url}/#/drive`);
  await page.waitForSelector('select[name=course] option[value=slalom]', { state: 'attached' });
  await page.fill('input[name=trainee]', 'e2e-untrained');
  await page.selectOption('select[name=guidance]', 'fixed');
  await page.selectOption('select[name=speed]', 'constant');
  await page.fill('input[name=kmh]', '80');
  await page.selectOption('select[name=expert]', 'cnn');
  await page.click('form button[type=submit]');
  await page.waitForURL(/#\/drive\/[^/]+$/);
  const id = decodeURIComponent(page.url().split('/').pop());
  await page.waitForSelector('.conn.open');
  assert.equal(await page.isVisible('[data-k=untrained-speed]'), false, 'no warning before the start');
  await page.click('button[data-command=start]');
  await page.waitForSelector('[data-k=untrained-speed]', { state: 'visible' });
  // The shipped model's range (models/README.md): 15–60 km/h.
  assert.match(await page.textContent('[data-k=untrained-speed]'), /expert trained on 15–60 km\/h/);
  await page.click('button[data-command=finish]');
  // The finish is done (recorded and indexed) once the summary opens; leaving
  // before it closed the socket mid-finish and the review could load the
  // session without its events (a flake in the full suite).
  await page.waitForSelector('dialog.summary[open]', { timeout: 15000 });
  await page.goto(`${server.url}/#/sessions/${encodeURIComponent(id)}`);
  await poll(async () => (await page.$$eval('table td', (tds) => tds.map((t) => t.textContent))).some((t) => /80 km\/h: outside the expert's 15–60 km\/h/.test(t)), { what: 'the event in the review' });
  assert.deepEqual(errors, []);
  await page.close();
});
