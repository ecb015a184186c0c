// End-to-end, a force-feedback wheel through WebHID (docs/wheels.md), with
// a fake WebHID in the page (fake-hid.mjs): a HID PID wheel and a G29, each
// a simulated rim turned by the force it is sent, at 500 Hz. For both
// protocols where it applies:
// 1. the session is created with `wheel: physical` from the form's Connect
//    button; guidance brings a released rim back at the report rate; with
//    the rim held still the constant-force output is the guidance torque in
//    sign and size (the PD law's steady value from the frames' `guidance`,
//    the server's `tick.wheel.guidance_torque_nm` on the same stream, and
//    the page's own force bar);
// 2. the raw axis maps to the right `wheel_angle_rad` (watched on the WebSocket);
// 3. the G29's range report at 900° and at 540°;
// 4. without WebHID the form disables the choice and says why;
// 5. the force is zero within 100 ms of the stop key, the stop button, the
//    tab going hidden, the WebSocket dropping (server killed) and the
//    stream stalling (server paused): the ms are printed.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { poll, startServer, useRig, watch } from './harness.mjs';
import { fakeDevices, fakeHidScript } from './fake-hid.mjs';

/** The bound on every stop, ms (docs/wheels.md). */
const ZERO_WITHIN_MS = 100;
const DEG = Math.PI / 180;

let server;
let browser;

useRig((r) => ({ server, browser } = r));


/** A page with the fake WebHID whose chooser offers `key` ('pid' or 'g29'). */
async function wheelPage(key) {
  const context = await browser.newContext({ viewport: { width: 1400, height: 900 } });
  await context.addInitScript(fakeHidScript, { devices: fakeDevices(), choose: key });
  const page = await context.newPage();
  const errors = watch(page);
  return { context, page, errors };
}

/** Fills the form for a physical-wheel session with full guidance at a cruise speed, connects the wheel, creates and starts the session. */
async function drivePhysical(page, url, { rangeDeg = 900, protocol, speed = 'constant' }) {
  await page.goto(`${url}/#/drive`);
  await page.waitForSelector('select[name=course] option[value=slalom]', { state: 'attached' });
  await page.fill('input[name=trainee]', 'e2e-wheel');
  await page.selectOption('select[name=guidance]', 'fixed');
  await page.selectOption('select[name=speed]', speed);
  if (speed === 'constant') await page.fill('input[name=kmh]', '30');
  await page.selectOption('select[name=wheel]', 'physical');
  await page.fill('input[name=wheel_range]', String(rangeDeg));
  await page.click('button[name=wheel_connect]');
  await poll(async () => (await page.getAttribute('[data-k=wheel-status]', 'data-protocol')) === protocol, { what: `the ${protocol} wheel connected` });
  await page.click('form button[type=submit]');
  await page.waitForURL(/#\/drive\/[^/]+$/);
  await page.waitForSelector('.conn.open');
  await page.click('button[data-command=start]');
  await poll(async () => (await page.getAttribute('main', 'data-session-state')) === 'running', { what: 'running' });
}

/** The fake device's log since `since` (page ms): kept small, since a long evaluation blocks the page (and a page blocked past the stream's 50 ms releases the guidance). */
const fakeLog = (page, key, since = -Infinity) => page.evaluate(([k, t0]) => window.__fakeHid.log.filter((e) => e.dev === k && e.t >= t0), [key, since]);
/** The state frames since `since`: time, stream, the server's guidance torque and wheel angle. */
const stateFrames = (page, since) =>
  page.evaluate((t0) => window.__fakeHid.ws.filter((f) => f.t >= t0 && f.dir === 'in' && f.msg.type === 'state').map((f) => ({ t: f.t, g: f.msg.guidance ?? null, torque_nm: f.msg.tick.wheel.guidance_torque_nm, angle_rad: f.msg.tick.wheel.angle_rad })), since);
const now = (page) => page.evaluate(() => performance.now());
const hold = (page, key, angleRad) => page.evaluate(([k, a]) => window.__fakeHid.hold(k, a == null ? null : window.__fakeHid.devices[k].rawOf(a)), [key, angleRad]);
const holdRaw = (page, key, raw) => page.evaluate(([k, r]) => window.__fakeHid.hold(k, r), [key, raw]);

/**
 * The force (fraction of the peak) in force at time `t` from the log's force
 * reports; with `before`, in force just before `t` (reports stamped `t` itself
 * not counted). The page's clock ticks in 0.1 ms, so the stop's own zero report
 * can carry the stop event's very time stamp; counted as "before", it made the
 * force look off already (a CI failure).
 */
function forceAt(log, t, { before = false } = {}) {
  let f = 0;
  for (const e of log) {
    if (before ? e.t >= t : e.t > t) break;
    if (e.force != null) f = e.force;
  }
  return f;
}

/**
 * Waits until the force has kept one sign above half the peak for 250 ms. The
 * rim's jump to a held angle is a burst of wheel rate, one of the CNN's
 * inputs: for a tick or two its target leaps and the force swings through
 * zero before it settles, so "the force is on" at one instant is not enough.
 */
async function steadyPull(page, key) {
  const steady = (log, t) => {
    const f = forceAt(log, t);
    const since = forceAt(log, t - 250);
    const recent = log.filter((e) => e.force != null && e.t > t - 250 && e.t <= t);
    return Math.abs(f) > 0.5 && Math.abs(since) > 0.5 && Math.sign(since) === Math.sign(f) && recent.every((e) => Math.abs(e.force) > 0.5 && Math.sign(e.force) === Math.sign(f));
  };
  await poll(async () => { const t = await now(page); return steady(await fakeLog(page, key, t - 3000), t); }, { what: 'a steady pull' });
}

/** How long after `t0` the force reached zero (and stayed there until `until`), ms; throws if it was zero already. */
function msToZero(log, t0, until = Infinity) {
  const before = forceAt(log, t0, { before: true });
  assert.ok(Math.abs(before) > 0.05, `the force was on before the stop (${before})`);
  const after = log.filter((e) => e.force != null && e.t >= t0 && e.t < until);
  const zero = after.find((e) => e.force === 0);
  assert.ok(zero, 'a zero force was sent');
  const later = after.filter((e) => e.t > zero.t && e.force !== 0);
  assert.deepEqual(later.map((e) => e.force), [], 'no force after the zero');
  return zero.t - t0;
}

/**
 * With the car standing still the expert's target is steady, so with the
 * rim held still the law's reference has settled on it and the torque is
 * the PD law's steady value, τ = P·(θd − θ) + f·τ_align, clipped to the
 * device's peak. Holds the rim at `offsets` from the target and pairs every
 * state frame with that value, the device's force then, and the server's own
 * `guidance_torque_nm` (its law on the same stream and the same angle).
 */
async function heldComparison(page, key, peakNm, offsetsRad) {
  const pairs = [];
  for (const d of offsetsRad) {
    const recent = (await stateFrames(page, (await now(page)) - 200)).filter((f) => f.g);
    const target = recent.at(-1).g.target_rad;
    const raw = await page.evaluate(([k, a]) => window.__fakeHid.devices[k].rawOf(a), [key, target + d]);
    await holdRaw(page, key, raw);
    const theta = await page.evaluate(([k, r]) => window.__fakeHid.devices[k].angleOf(r), [key, raw]);
    await page.waitForTimeout(300); // the server has the angle, the rate filter has settled
    const t0 = await now(page);
    await page.waitForTimeout(600);
    const log = await fakeLog(page, key, t0 - 1000);
    const frames = await stateFrames(page, t0 - 400);
    for (const [i, f] of frames.entries()) {
      const g = f.g;
      if (!g || f.t < t0) continue;
      // A frame more than 50 ms late (a loaded machine) lets the law release and re-engage: skip the 400 ms after one.
      const recentGap = frames.slice(0, i + 1).filter((x) => x.t > f.t - 400).some((x, j, a) => j > 0 && x.t - (a[j - 1]?.t ?? x.t) > 50);
      if (recentGap) continue;
      const clip = (v) => Math.max(-peakNm, Math.min(peakNm, v));
      pairs.push({
        offset_deg: d / DEG,
        target_rad: g.target_rad,
        expected: clip(g.stiffness_nm_per_rad * (g.target_rad - theta) + g.feedforward * g.align_torque_nm),
        server: clip(f.torque_nm),
        device: forceAt(log, f.t) * peakNm,
      });
    }
  }
  const diffs = (k) => pairs.map((p) => Math.abs(p[k] - p.device)).sort((a, b) => a - b);
  const p90 = (d) => d[Math.min(d.length - 1, Math.floor(d.length * 0.9))] ?? NaN;
  const signOk = pairs.filter((p) => Math.abs(p.expected) < 0.05 || Math.sign(p.expected) === Math.sign(p.device)).length;
  return {
    n: pairs.length,
    signAgreement: signOk / pairs.length,
    p90VsExpected_nm: p90(diffs('expected')),
    worstVsExpected_nm: diffs('expected').at(-1),
    p90VsServer_nm: p90(diffs('server')),
    worstVsServer_nm: diffs('server').at(-1),
    pairs,
  };
}

/**
 * The device's torque against the page's own output (the force bar, drawn
 * each animation frame), sampled together while the rim is held: the
 * median |Δ| (a frame that lands on a re-engagement after a stall differs).
 */
async function deviceVsLaw(page, key, peakNm) {
  const d = [];
  for (let i = 0; i < 11; i++) {
    const s = await page.evaluate(
      ([k, peak]) =>
        new Promise((done) =>
          requestAnimationFrame(() => {
            const bar = document.querySelector('.force-bar');
            const log = window.__fakeHid.log.filter((e) => e.dev === k && e.force != null);
            done({ page_nm: Number(bar.dataset.torqueNm), device_nm: (log.at(-1)?.force ?? 0) * peak });
          }),
        ),
      [key, peakNm],
    );
    d.push(Math.abs(s.page_nm - s.device_nm));
    await page.waitForTimeout(30);
  }
  d.sort((a, b) => a - b);
  return { median: d[5], worst: d[10] };
}

/** The last `wheel_angle_rad` the page sent, after `t0`, and the server's wheel angle echoed in the frames. */
async function sentAngle(page, t0) {
  await page.waitForTimeout(200);
  return page.evaluate((t) => {
    const ws = window.__fakeHid.ws.filter((f) => f.t > t && f.dir !== 'close');
    const out = ws.filter((f) => f.dir === 'out' && f.msg.type === 'input');
    const frames = ws.filter((f) => f.dir === 'in' && f.msg.type === 'state');
    return { sent: out.at(-1)?.msg.wheel_angle_rad, hand: out.at(-1)?.msg.hand_angle_rad, server: frames.at(-1)?.msg.tick.wheel.angle_rad };
  }, t0);
}

for (const [key, protocol, peakNm] of [['pid', 'HID PID', 2], ['g29', 'Logitech classic', 2.2]]) {
  test(`${protocol}: the force follows the guidance torque in sign and size, and the axis maps to the wheel angle`, async () => {
    const { context, page, errors } = await wheelPage(key);
    try {
      // Pedals and no throttle: the car stands still, so the expert's target is steady.
      await drivePhysical(page, server.url, { protocol, speed: 'pedals' });
      await poll(async () => (await stateFrames(page, (await now(page)) - 500)).some((f) => f.g), { what: 'guidance streams' });
      // The session's τ_max is the wheel's peak (below the default 3 N·m), in the stream too.
      const streamed = (await stateFrames(page, (await now(page)) - 500)).filter((f) => f.g).at(-1).g;
      assert.equal(streamed.torque_max_nm, peakNm, "the stream's τ_max is the wheel's peak");
      // Forces flow at the device's rate while the rim turns freely under guidance.
      // Released 20° off the target, guidance brings the rim back: forces flow at the device's rate.
      const target0 = (await stateFrames(page, (await now(page)) - 200)).filter((f) => f.g).at(-1).g.target_rad;
      await hold(page, key, target0 + 20 * DEG);
      await page.waitForTimeout(300);
      const steps = () => page.evaluate(() => ({ t: performance.now(), steps: Number(document.querySelector('.force-bar').dataset.steps) }));
      const s0 = await steps();
      await hold(page, key, null);
      // The rim's distance from the target, every 50 ms for 1.5 s.
      const errs = [];
      for (let i = 0; i < 30; i++) {
        await page.waitForTimeout(50);
        const rim = await page.evaluate((k) => window.__fakeHid.devices[k].wheel.angle, key);
        const target = (await stateFrames(page, (await now(page)) - 200)).filter((f) => f.g).at(-1).g.target_rad;
        errs.push(Math.abs(rim - target));
      }
      const closest = Math.min(...errs);
      const late = errs.slice(20);
      const s1 = await steps();
      const free = (await fakeLog(page, key, s0.t)).filter((e) => e.force != null);
      const stepHz = (s1.steps - s0.steps) / ((s1.t - s0.t) / 1000);
      const meanErr = late.reduce((a, b) => a + b, 0) / late.length;
      console.log(
        `${protocol}: released 20° off, the rim came within ${(closest / DEG).toFixed(2)}° of the target, and was ${(meanErr / DEG).toFixed(2)}° (mean) from it 1–1.5 s later; ` +
          `the law stepped ${stepHz.toFixed(0)} times/s, ${(free.length / ((s1.t - s0.t) / 1000)).toFixed(0)} force reports/s (a report repeating the last bytes is not sent)`,
      );
      assert.ok(stepHz >= 250, `the loop runs at the input-report rate: ${stepHz} steps/s`);
      assert.ok(free.length > 30, `force reports while the rim comes back: ${free.length}`);
      // Guidance pulls the rim back to the target (a wrong sign would run it away to the lock). How close it
      // stays depends on the page's latency: on a loaded machine a light rim with no hand on it can
      // limit-cycle by several degrees (docs/wheels.md), so only the pull is asserted.
      assert.ok(closest < 5 * DEG, `guidance pulls the released rim back to the target: closest ${closest / DEG}°`);

      const quantum = key === 'g29' ? peakNm / 127 : peakNm / 10000;
      const held = await heldComparison(page, key, peakNm, [0.5 * DEG, -0.5 * DEG, 1.5 * DEG, -2 * DEG, 12 * DEG, -12 * DEG]);
      console.log(
        `${protocol}: rim held at 6 offsets from the target, ${held.n} frames: sign agreement ${(held.signAgreement * 100).toFixed(0)} %, ` +
          `|τ_device − P·(θd−θ) − f·τ_align| p90 ${held.p90VsExpected_nm.toFixed(4)} (worst ${held.worstVsExpected_nm.toFixed(4)}) N·m, ` +
          `|τ_device − τ_server| p90 ${held.p90VsServer_nm.toFixed(4)} (worst ${held.worstVsServer_nm.toFixed(4)}) N·m ` +
          `(torques ${held.pairs.filter((_, i) => i % 9 === 0).map((p) => p.device.toFixed(2)).join(', ')} N·m)`,
      );
      assert.ok(held.n >= 30, `frames compared: ${held.n}`);
      assert.equal(held.signAgreement, 1, `sign: ${JSON.stringify(held.pairs.slice(0, 6))}`);
      // Within one force step of the device (8 bits on the G29) and 0.05 N·m of settling, for 90 % of the frames
      // (the rest: a loaded machine delays a frame past the stream's 50 ms now and then, and guidance re-engages).
      const tol = quantum + 0.05;
      assert.ok(held.p90VsExpected_nm <= tol, `size vs the PD law: p90 ${held.p90VsExpected_nm} N·m: ${JSON.stringify(held.pairs.filter((p) => Math.abs(p.expected - p.device) > tol).slice(0, 4))}`);
      assert.ok(held.p90VsServer_nm <= tol, `size vs the server's torque: p90 ${held.p90VsServer_nm} N·m`);
      assert.ok(held.pairs.some((p) => Math.abs(p.device) < peakNm * 0.9 && Math.abs(p.device) > 0.1), 'some torques below the peak');
      assert.ok(held.pairs.some((p) => Math.abs(Math.abs(p.device) - peakNm) <= quantum), 'some at the peak');

      const chain = await deviceVsLaw(page, key, peakNm);
      console.log(`${protocol}: the device's torque vs the page's force bar: median |Δ| ${chain.median.toFixed(4)} N·m (worst ${chain.worst.toFixed(4)})`);
      assert.ok(chain.median <= quantum + 1e-3, `device torque = the page's torque: median ${chain.median}`);

      // The axis: a known raw value gives the angle the page sends, and the server drives with it.
      const cases = key === 'pid' ? [[3277, -(3277 / 32767) * 450 * DEG], [-32767, 450 * DEG], [0, 0]] : [[21845, (1 - 21845 / 32767.5) * 450 * DEG], [65535, -450 * DEG], [0, 450 * DEG]];
      for (const [raw, want] of cases) {
        const t = await now(page);
        await holdRaw(page, key, raw);
        const got = await sentAngle(page, t);
        console.log(`${protocol}: raw ${raw} → wheel_angle_rad ${got.sent?.toFixed(6)} (expected ${want.toFixed(6)}), server wheel angle ${got.server?.toFixed(6)}`);
        assert.ok(Math.abs(got.sent - want) < 1e-6, `raw ${raw}: sent ${got.sent}, expected ${want}`);
        assert.equal(got.hand, undefined, 'no hand angle in a physical session');
        assert.ok(Math.abs(got.server - want) < 1e-6, `the server's wheel angle is the measured one: ${got.server}`);
      }
      await holdRaw(page, key, null);
      assert.deepEqual(errors, []);
    } finally {
      await context.close();
    }
  });
}

test('G29: the rotation range report at 900° and at 540°, and the axis over each', async () => {
  const { context, page, errors } = await wheelPage('g29');
  try {
    await drivePhysical(page, server.url, { protocol: 'Logitech classic' });
    const hex = (e) => e.bytes.map((b) => b.toString(16).padStart(2, '0')).join(' ');
    const init = (await fakeLog(page, 'g29')).filter((e) => e.kind === 'output').slice(0, 2).map(hex);
    assert.deepEqual(init, ['f5 00 00 00 00 00 00', 'f8 81 84 03 00 00 00'], 'autocentre off, then 900° (0x0384)');
    // Back to the form, another range: the wheel gets it at once.
    await page.goto(`${server.url}/#/drive`);
    await page.selectOption('select[name=wheel]', 'physical');
    await page.fill('input[name=wheel_range]', '540');
    await page.dispatchEvent('input[name=wheel_range]', 'change');
    await poll(async () => (await fakeLog(page, 'g29')).some((e) => hex(e) === 'f8 81 1c 02 00 00 00'), { what: 'the 540° range report (0x021c)' });
    assert.match(await page.textContent('[data-k=wheel-status]'), /range 540°/);
    await page.click('form button[type=submit]');
    await page.waitForURL(/#\/drive\/[^/]+$/);
    await page.waitForSelector('.conn.open');
    await page.click('button[data-command=start]');
    const t = await now(page);
    await holdRaw(page, 'g29', 0);
    const got = await sentAngle(page, t);
    console.log(`G29 at 540°: full left (raw 0) → ${(got.sent / DEG).toFixed(3)}°`);
    assert.ok(Math.abs(got.sent - 270 * DEG) < 1e-9, `full left at 540° is +270°: ${got.sent}`);
    assert.deepEqual(errors, []);
  } finally {
    await context.close();
  }
});

test('without WebHID (Firefox, Safari) the form disables the choice and says why', async () => {
  const context = await browser.newContext();
  await context.addInitScript(() => Object.defineProperty(Navigator.prototype, 'hid', { configurable: true, get: () => undefined }));
  const page = await context.newPage();
  const errors = watch(page);
  try {
    await page.goto(`${server.url}/#/drive`);
    await page.waitForSelector('select[name=wheel]');
    assert.equal(await page.isDisabled('select[name=wheel] option[value=physical]'), true);
    assert.match(await page.textContent('[data-k=no-webhid]'), /no WebHID.*Chromium/s);
    assert.deepEqual(errors, []);
  } finally {
    await context.close();
  }
});

for (const [key, protocol] of [['pid', 'HID PID'], ['g29', 'Logitech classic']]) {
  test(`${protocol}: zero force within ${ZERO_WITHIN_MS} ms of the stop key, the stop button and the tab going hidden`, async () => {
    const { context, page, errors } = await wheelPage(key);
    try {
      // Pedals and no throttle: the car stands, the expert's target is steady, so
      // the rim held 40° off it feels a steady pull (a moving target could pass
      // through the held angle just as the stop comes, and the force with it).
      await drivePhysical(page, server.url, { protocol, speed: 'pedals' });
      await poll(async () => (await stateFrames(page, (await now(page)) - 500)).some((f) => f.g), { what: 'guidance streams' });
      const target = (await stateFrames(page, (await now(page)) - 500)).filter((f) => f.g).at(-1).g.target_rad;
      const pull = async () => {
        await hold(page, key, target + 40 * DEG);
        await steadyPull(page, key);
      };
      // The stop's time is taken in the page when its event fires (capture phase, before the app's listeners).
      await page.evaluate(() => {
        for (const type of ['keydown', 'click']) window.addEventListener(type, () => (window.__stopEventAt = performance.now()), { capture: true });
      });
      // A loaded machine can hold a state frame back past the stream's 50 ms,
      // and the law then releases by itself (the stall test below measures
      // that): if the force was already off when the stop came and a frame
      // gap that long preceded it, lift and try again (at most 5 times).
      const stallBefore = async (t0) => {
        const ts = (await stateFrames(page, t0 - 1000)).filter((f) => f.t <= t0).map((f) => f.t);
        return ts.some((t, i) => i > 0 && t - ts[i - 1] > 50) || (ts.length > 0 && t0 - ts.at(-1) > 50);
      };
      const measure = async (name, trigger, lift) => {
        let t0, log;
        for (let attempt = 1; ; attempt++) {
          await pull();
          const tBefore = await now(page);
          await trigger();
          await page.waitForTimeout(300);
          t0 = await page.evaluate(() => window.__stopEventAt);
          assert.ok(t0 >= tBefore, 'the stop event was seen');
          log = await fakeLog(page, key, t0 - 3000);
          if (Math.abs(forceAt(log, t0, { before: true })) > 0.05 || attempt === 5 || !(await stallBefore(t0))) break;
          console.log(`${protocol}: ${name}: a stalled frame released the force before the stop; again (attempt ${attempt})`);
          await lift();
        }
        const ms = msToZero(log, t0);
        console.log(`${protocol}: ${name} → zero force in ${ms.toFixed(1)} ms`);
        assert.ok(ms <= ZERO_WITHIN_MS, `${name}: ${ms} ms`);
        await lift();
        await poll(async () => Math.abs(forceAt(await fakeLog(page, key, (await now(page)) - 3000), await now(page))) > 0.5, { what: `the force back after ${name}` });
      };
      await measure('Escape', () => page.keyboard.press('Escape'), () => page.click('button[name=force_resume]'));
      await measure('stop button', () => page.click('button[name=force_stop]'), () => page.click('button[name=force_resume]'));
      const visibility = (state) =>
        page.evaluate((s) => {
          window.__stopEventAt = performance.now();
          Object.defineProperty(document, 'visibilityState', { configurable: true, get: () => s });
          document.dispatchEvent(new Event('visibilitychange'));
        }, state);
      await measure('tab hidden', () => visibility('hidden'), () => visibility('visible'));
      assert.deepEqual(errors, []);
    } finally {
      await context.close();
    }
  });
}

test(`WebSocket drop and stream stall: zero force within ${ZERO_WITHIN_MS} ms (both protocols)`, async () => {
  for (const [key, protocol] of [['pid', 'HID PID'], ['g29', 'Logitech classic']]) {
    for (const how of ['stall', 'drop']) {
      const own = await startServer();
      const { context, page } = await wheelPage(key);
      try {
        await drivePhysical(page, own.url, { protocol });
        await hold(page, key, 40 * DEG);
        await steadyPull(page, key);
        let t0;
        if (how === 'drop') {
          t0 = await now(page);
          await own.stop({ crash: true });
        } else {
          process.kill(own.pid, 'SIGSTOP');
          await page.waitForTimeout(50);
          // The stall starts with the last state frame the page received.
          t0 = (await stateFrames(page, (await now(page)) - 1000)).at(-1).t;
        }
        await page.waitForTimeout(400);
        const ms = msToZero(await fakeLog(page, key, t0 - 3000), t0);
        console.log(`${protocol}: ${how === 'drop' ? 'server killed (WebSocket drop)' : 'server paused (last stream)'} → zero force in ${ms.toFixed(1)} ms`);
        assert.ok(ms <= ZERO_WITHIN_MS, `${how}: ${ms} ms`);
      } finally {
        if (how === 'stall') process.kill(own.pid, 'SIGCONT');
        await context.close();
        await own.stop({ crash: true });
      }
    }
  }
});
