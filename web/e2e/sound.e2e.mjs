// End-to-end, the drive page's sound (WebAudio), read from the mute
// button's data attributes (the values handed to the audio graph) and the
// level the graph's analyser hears. One pedal session on the ISO 3888-2
// lane change, driven with the keyboard straight ahead into the obstacle:
// 1. before any gesture there is no audio context; Start makes it; the
//    engine note idles at 26.67 Hz standing and rises with speed in 1st
//    under full throttle (↑), and the box shifts up when the throttle
//    lifts; driving straight the tyres are silent; hitting the obstacle's
//    cones plays thocks and entering its area the gate warning;
//    a hard turn at speed makes the tyres squeal;
// 2. pausing, hiding the tab (the page is told so: headless Chromium does
//    not hide pages) and muting (M) take every gain to 0 and the output to
//    silence; the mute outlives a reload (no context is made while muted),
//    the button unmutes, and finishing the run silences it again.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { DESKTOP, poll, useRig, watch } from './harness.mjs';

/** 800 rpm / 60 × 4 cylinders / 2 (lib/sound.ts). */
const IDLE_HZ = 800 / 30;
/** Below this RMS the output counts as silent (a fade to 0 is at e⁻⁸ of its level in 0.5 s). */
const SILENT_RMS = 1e-3;

let server;
let browser;
let context;
let page;
let errors;

useRig(async (r) => {
  ({ server, browser, context } = r);
  page = await context.newPage();
  errors = watch(page);
}, { context: DESKTOP });


const NUMERIC = ['engineHz', 'rpm', 'gear', 'cutoffHz', 'engineGain', 'tyreLevel', 'tyreGain', 'masterGain', 'coneSounds', 'gateSounds', 'level'];
/** The sound state on the mute button, numbers as numbers, with the HUD's speed of the same frame. */
const sound = () => page.$eval('button.sound-toggle', (b, numeric) => {
  const d = { ...b.dataset, pressed: b.getAttribute('aria-pressed'), kmh: document.querySelector('[data-k=speed]')?.textContent };
  for (const k of [...numeric, 'kmh']) d[k] = Number(d[k]);
  return d;
}, NUMERIC);
const sessionState = () => page.getAttribute('main', 'data-session-state');
const silent = (s) => s.engineGain === 0 && s.tyreGain === 0 && s.masterGain === 0;

test('the engine note follows speed through the gears; cone hits and a lost gate sound', async () => {
  await page.goto(`${server.url}/#/drive`);
  await page.waitForSelector('select[name=course] option[value="iso3888-2"]', { state: 'attached' });
  await page.fill('input[name=trainee]', 'e2e-sound');
  await page.selectOption('select[name=course]', 'iso3888-2');
  await page.selectOption('select[name=guidance]', 'off');
  await page.selectOption('select[name=speed]', 'pedals');
  await page.selectOption('select[name=expert]', 'd1');
  await page.click('form button[type=submit]');
  await page.waitForURL(/#\/drive\/[^/]+$/);
  await page.waitForSelector('.conn.open');

  // Sound on by default, but no audio context before a gesture on this page; the engine at rest.
  let s = await sound();
  assert.equal(s.muted, 'false');
  assert.equal(s.pressed, 'false');
  assert.equal(s.audio, 'off');
  assert.ok(Math.abs(s.engineHz - IDLE_HZ) < 0.01 && s.gear === 1, `idle: ${JSON.stringify(s)}`);
  assert.ok(silent(s), 'silent before the run starts');

  await page.click('button[data-command=start]');
  await poll(async () => (await sessionState()) === 'running', { what: 'running' });
  s = await poll(async () => {
    const v = await sound();
    return v.audio === 'running' && v.masterGain === 1 ? v : null;
  }, { what: 'the audio context running after Start' });
  assert.ok(Math.abs(s.engineHz - IDLE_HZ) < 0.5, `standing, the engine idles: ${s.engineHz} Hz`);

  // Full throttle (↑) in 1st: the note rises with the speed.
  const samples = [];
  await page.keyboard.down('ArrowUp');
  try {
    await poll(async () => {
      const v = await sound();
      samples.push({ kmh: v.kmh, hz: v.engineHz, rpm: v.rpm, gear: v.gear, tyre: v.tyreGain, gain: v.engineGain, level: v.level });
      return v.kmh >= 32;
    }, { timeoutMs: 15000, intervalMs: 150, what: 'speed from the throttle' });
  } finally {
    await page.keyboard.up('ArrowUp');
  }
  const first = samples.filter((p) => p.gear === 1 && p.kmh >= 8);
  assert.ok(first.length >= 4, `samples in 1st above the clutch's slip: ${JSON.stringify(samples)}`);
  for (let i = 1; i < first.length; i++) {
    if (first[i].kmh > first[i - 1].kmh) assert.ok(first[i].hz > first[i - 1].hz, `the note rises with speed: ${JSON.stringify(first.slice(i - 1, i + 1))}`);
  }
  const top = samples.at(-1);
  assert.ok(top.hz > 4 * IDLE_HZ, `at ${top.kmh} km/h in 1st the note is far above idle: ${top.hz} Hz`);
  for (const p of samples) assert.ok(Math.abs(p.hz - p.rpm / 30) < 0.05, `the note is the firing rate rpm / 30: ${JSON.stringify(p)}`);
  assert.ok(samples.every((p) => p.tyre === 0), 'straight ahead the tyres are silent');
  assert.ok(samples.every((p) => p.gain > 0), 'the engine sounds while running');
  const heard = Math.max(...samples.map((p) => p.level));
  assert.ok(heard > SILENT_RMS, `sound leaves the graph: RMS ${heard}`);

  // Off the throttle the box shifts up (no load: at 2500 rpm; 1st would turn 3900 at 32 km/h).
  s = await poll(async () => {
    const v = await sound();
    return v.gear >= 2 ? v : null;
  }, { what: 'an upshift off the throttle' });
  assert.ok(s.rpm <= 2500, `after the shift: ${s.rpm} rpm in gear ${s.gear}`);

  // Coasting straight into the obstacle: a thock per cone (up to three a frame), the gate warning.
  await poll(async () => (await sound()).coneSounds >= 1, { timeoutMs: 30000, what: 'a cone sound' });
  s = await poll(async () => {
    const v = await sound();
    return v.gateSounds >= 1 ? v : null;
  }, { timeoutMs: 15000, what: 'the lost-gate warning' });
  const hits = Number(await page.textContent('[data-k=cones]'));
  assert.ok(hits >= 1 && s.coneSounds <= hits, `${s.coneSounds} cone sounds for ${hits} cones hit`);

  // A hard turn at speed (← held, throttle on): the tyres squeal, up to full at the limit.
  const kmhBefore = s.kmh;
  let squeal;
  await page.keyboard.down('ArrowUp');
  await page.keyboard.down('ArrowLeft');
  try {
    squeal = await poll(async () => {
      const v = await sound();
      return v.tyreLevel > 0.2 ? v : null;
    }, { timeoutMs: 6000, intervalMs: 100, what: 'tyre squeal in a hard turn' });
  } finally {
    await page.keyboard.up('ArrowLeft');
    await page.keyboard.up('ArrowUp');
  }
  assert.ok(squeal.tyreGain > 0 && squeal.tyreGain <= 2, `the squeal's gain follows its level: ${JSON.stringify(squeal)}`);
  console.log(`sound: idle ${IDLE_HZ.toFixed(2)} Hz, ${top.hz} Hz at ${top.kmh} km/h in 1st, peak RMS ${heard}; ${s.coneSounds} thocks for ${hits} cones, ${s.gateSounds} gate warnings; squeal ${squeal.tyreLevel} at ${squeal.kmh} km/h (from ${kmhBefore})`);
});

test('pause, a hidden tab and mute silence it; the mute outlives a reload; finishing silences it', async () => {
  // Pause (Space): every gain to 0, the output falls silent; Space again brings it back.
  await page.keyboard.press('Space');
  await poll(async () => (await sessionState()) === 'paused', { what: 'paused' });
  assert.ok(silent(await sound()), 'paused: silent');
  await poll(async () => (await sound()).level < SILENT_RMS, { what: 'silence when paused' });
  await page.keyboard.press('Space');
  await poll(async () => (await sessionState()) === 'running', { what: 'running again' });
  await poll(async () => (await sound()).engineGain > 0, { what: 'the engine back' });

  // A hidden tab (as the browser tells the page) is silent too.
  const setHidden = (hidden) => page.evaluate((h) => {
    Object.defineProperty(document, 'visibilityState', { configurable: true, get: () => (h ? 'hidden' : 'visible') });
    document.dispatchEvent(new Event('visibilitychange'));
  }, hidden);
  await setHidden(true);
  assert.ok(silent(await sound()), 'hidden: silent');
  await setHidden(false);
  assert.ok((await sound()).engineGain > 0, 'shown again: the engine');

  // M mutes: pressed, every gain 0, silence, remembered.
  await page.keyboard.press('KeyM');
  let s = await sound();
  assert.equal(s.pressed, 'true');
  assert.equal(s.muted, 'true');
  assert.ok(silent(s), `muted: ${JSON.stringify(s)}`);
  assert.equal(await page.evaluate(() => localStorage.getItem('drivecoach.muted')), 'true');
  await poll(async () => (await sound()).level < SILENT_RMS, { what: 'silence when muted' });

  // The mute outlives a reload; muted, no audio context is made even by a gesture.
  await page.reload();
  await page.waitForSelector('.conn.open');
  s = await sound();
  assert.equal(s.pressed, 'true');
  assert.equal(s.muted, 'true');
  await poll(async () => ['paused', 'running'].includes(await sessionState()), { what: 'the session after the reload' });
  if ((await sessionState()) !== 'running') await page.click('button[data-command=start]');
  await poll(async () => (await sessionState()) === 'running', { what: 'running after the reload' });
  await page.waitForTimeout(300);
  s = await sound();
  assert.ok(silent(s), `still muted after the reload: ${JSON.stringify(s)}`);
  assert.equal(s.audio, 'off');

  // The button unmutes (a click is a gesture: the context starts).
  await page.click('button.sound-toggle');
  s = await poll(async () => {
    const v = await sound();
    return v.audio === 'running' && v.engineGain > 0 ? v : null;
  }, { what: 'sound after unmuting' });
  assert.equal(s.pressed, 'false');
  assert.equal(await page.evaluate(() => localStorage.getItem('drivecoach.muted')), 'false');

  // Finishing the run silences it.
  await page.click('button[data-command=finish]');
  await page.waitForSelector('dialog.summary[open]', { timeout: 15000 });
  await poll(async () => silent(await sound()), { what: 'silence after the finish' });
  assert.deepEqual(errors, []);
});
