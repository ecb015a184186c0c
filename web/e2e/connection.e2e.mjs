// End-to-end, inputs and connection: a cruise-control session, keyboard and
// pointer steering reaching the server (the hand angle it echoes), and the drive page shows its WebSocket state, keeps
// reconnecting with backoff while the server is down (killed), and once the
// server is back and reports the session over (a crash ends live sessions;
// the recording is repaired) it stops retrying and says so in words, with a
// link to the review. A graceful shutdown instead ends the session with its
// summary, which the drive test covers.
import { after, before, test } from 'node:test';
import assert from 'node:assert/strict';
import { join } from 'node:path';
import { outDir, poll, startBrowser, startServer } from './harness.mjs';

let server;
let browser;

before(async () => {
  server = await startServer();
  browser = await startBrowser();
});

after(async () => {
  await browser?.close();
  await server?.stop();
});

test('cruise, keyboard and pointer steer; after a server crash the page retries, then says the session is over', async () => {
  const r = await fetch(`${server.url}/api/sessions`, { method: 'POST', headers: { 'Content-Type': 'application/json' }, body: JSON.stringify({ mode: 'trainee', trainee: 'e2e-cleo', speed: { kind: 'constant', kmh: 30 } }) });
  assert.equal(r.status, 201);
  const { id } = await r.json();
  const context = await browser.newContext({ viewport: { width: 1280, height: 800 } });
  const page = await context.newPage();
  await page.goto(`${server.url}/#/drive/${id}`);
  await page.waitForSelector('.conn.open');
  await page.click('button[data-command=start]');
  await poll(async () => (await page.getAttribute('main', 'data-session-state')) === 'running', { what: 'running' });

  // Cruise: the server holds 30 km/h without pedals; the HUD shows the target.
  await poll(async () => (await page.textContent('[data-k=target]')) === 'cruise 30', { what: 'the cruise target' });
  await poll(async () => Number(await page.textContent('[data-k=speed]')) >= 10, { what: 'the car to speed up on cruise' });

  // Keyboard: holding ← turns the hand left (positive); let go, it holds; C centres it.
  await page.keyboard.down('ArrowLeft');
  await page.waitForTimeout(400);
  const held = await poll(async () => {
    const v = Number(await page.textContent('[data-k=hand]'));
    return v > 20 ? v : null;
  }, { what: 'the hand to turn left from the keyboard' });
  await page.keyboard.up('ArrowLeft');
  await page.waitForTimeout(300);
  assert.ok(Number(await page.textContent('[data-k=hand]')) > 20, 'the hand holds its angle without a key');
  await page.keyboard.down('KeyC');
  await poll(async () => Math.abs(Number(await page.textContent('[data-k=hand]'))) < 1, { what: 'centring (C)' });
  await page.keyboard.up('KeyC');
  assert.equal((await page.textContent('[data-k=source]')).trim(), 'keyboard');
  assert.ok(held > 20);

  // Pointer: drag the wheel's rim from the top a quarter turn to the left.
  const box = await (await page.$('.wheel-canvas')).boundingBox();
  const cx = box.x + box.width / 2;
  const cy = box.y + box.height / 2;
  const rim = box.width * 0.36;
  await page.mouse.move(cx, cy - rim);
  await page.mouse.down();
  for (let i = 1; i <= 10; i++) {
    const a = (i / 10) * (Math.PI / 2);
    await page.mouse.move(cx - Math.sin(a) * rim, cy - Math.cos(a) * rim);
  }
  await page.mouse.up();
  assert.equal((await page.textContent('[data-k=source]')).trim(), 'pointer');
  // The page did not reflow under the pointer when the steering source changed.
  assert.deepEqual(await (await page.$('.wheel-canvas')).boundingBox(), box, 'the wheel stayed where the drag began');
  await poll(async () => Math.abs(Number(await page.textContent('[data-k=hand]')) - 90) < 5, { what: 'the hand at +90° after the drag' });

  // The server crashes (kill -9): the badge says the connection is lost and retries.
  const { port, dataDir } = server;
  await server.stop({ keepData: true, crash: true });
  await page.waitForSelector('.conn.waiting', { timeout: 10000 });
  assert.match(await page.textContent('.conn'), /retrying in \d+\.\d s/);
  await page.screenshot({ path: join(outDir, 'reconnecting.png') });

  // Server back on the same port and data: it repaired the recording and
  // the session is over; the page stops retrying and says so.
  server = await startServer([], { port, dataDir });
  const alert = await page.waitForSelector('.toast .error', { timeout: 30000 });
  assert.match(await alert.textContent(), /This session is (aborted|finished) on the server/);
  assert.equal(await page.getAttribute('.toast .error a', 'href'), `#/sessions/${id}`);
  await page.waitForSelector('.conn.closed');
  await context.close();
});
