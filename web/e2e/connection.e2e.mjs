// End-to-end, connection: the drive page shows its WebSocket state, keeps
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

test('the drive page retries after a server crash, then says the session is over', async () => {
  const r = await fetch(`${server.url}/api/sessions`, { method: 'POST', headers: { 'Content-Type': 'application/json' }, body: JSON.stringify({ mode: 'trainee', trainee: 'e2e-cleo' }) });
  assert.equal(r.status, 201);
  const { id } = await r.json();
  const context = await browser.newContext({ viewport: { width: 1280, height: 800 } });
  const page = await context.newPage();
  await page.goto(`${server.url}/#/drive/${id}`);
  await page.waitForSelector('.conn.open');
  await page.click('button[data-command=start]');
  await poll(async () => (await page.getAttribute('main', 'data-session-state')) === 'running', { what: 'running' });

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
