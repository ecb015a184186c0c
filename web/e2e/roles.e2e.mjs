// End-to-end, roles: the server runs with tokens. The app asks for a token,
// says in words when it is wrong, shows a trainee only their own sessions
// (and no delete), refuses another trainee's session, and shows an
// instructor everything. The WebSocket opens with a ticket, not the token.
import { after, before, test } from 'node:test';
import assert from 'node:assert/strict';
import { mkdtempSync, rmSync, writeFileSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { outDir, startBrowser, startServer } from './harness.mjs';

const TOKENS = { ines: 'instructor-token-e2e-0123456789', ana: 'trainee-token-ana-0123456789', ben: 'trainee-token-ben-0123456789' };
let server;
let browser;
let confDir;
const ids = {};

before(async () => {
  confDir = mkdtempSync(join(tmpdir(), 'drivecoach-e2e-conf-'));
  const conf = join(confDir, 'drivecoach.toml');
  writeFileSync(conf, `[auth]\nmode = "tokens"\n` +
    `[[auth.tokens]]\ntoken = "${TOKENS.ines}"\nrole = "instructor"\nname = "ines"\n` +
    `[[auth.tokens]]\ntoken = "${TOKENS.ana}"\nrole = "trainee"\nname = "ana"\n` +
    `[[auth.tokens]]\ntoken = "${TOKENS.ben}"\nrole = "trainee"\nname = "ben"\n`);
  server = await startServer(['--config', conf]);
  browser = await startBrowser();
  for (const who of ['ana', 'ben']) {
    const r = await fetch(`${server.url}/api/sessions`, {
      method: 'POST',
      headers: { Authorization: `Bearer ${TOKENS[who]}`, 'Content-Type': 'application/json' },
      body: JSON.stringify({ mode: 'trainee', course: 'slalom' }),
    });
    const text = await r.text();
    assert.equal(r.status, 201, `create as ${who}: ${text}`);
    ids[who] = JSON.parse(text).id;
  }
});

after(async () => {
  await browser?.close();
  await server?.stop();
  if (confDir) rmSync(confDir, { recursive: true, force: true });
});

async function signIn(page, token) {
  await page.goto(`${server.url}/`);
  await page.waitForSelector('input[name=token]');
  await page.fill('input[name=token]', token);
  await page.click('form button[type=submit]');
}

test('a trainee signs in with a token and sees only their own sessions', async () => {
  const context = await browser.newContext({ viewport: { width: 1280, height: 800 } });
  const page = await context.newPage();
  await signIn(page, 'not-a-token');
  const err = await page.waitForSelector('.error');
  assert.match(await err.textContent(), /Sign-in failed: .+/);

  await signIn(page, TOKENS.ana);
  await page.waitForSelector('#who .badge');
  assert.match(await page.textContent('#who'), /ana · trainee/);
  assert.match(await page.textContent('#nav'), /My sessions/);
  await page.goto(`${server.url}/#/sessions`);
  await page.waitForSelector(`tr[data-session="${ids.ana}"]`);
  assert.equal(await page.$(`tr[data-session="${ids.ben}"]`), null, "ben's session is not listed for ana");
  assert.equal(await page.$('table.sessions button'), null, 'no delete for trainees');
  assert.equal(await page.getAttribute('input[name=trainee]', 'readonly'), '');

  // Another trainee's session: refused, in words.
  await page.goto(`${server.url}/#/sessions/${ids.ben}`);
  const refused = await page.waitForSelector('.error');
  assert.match(await refused.textContent(), /Could not load session/);

  // Driving: the WebSocket opens with a single-use ticket; the token never goes into its URL.
  const sockets = [];
  page.on('websocket', (ws) => sockets.push(ws.url()));
  await page.goto(`${server.url}/#/drive/${ids.ana}`);
  await page.waitForSelector('.conn.open');
  assert.equal(sockets.length, 1);
  assert.match(sockets[0], /[?&]ticket=[0-9a-f]{64}$/);
  assert.ok(!sockets[0].includes(TOKENS.ana), 'no token in the WebSocket URL');
  await page.screenshot({ path: join(outDir, 'trainee-drive.png') });
  await context.close();
});

test('an instructor sees every session', async () => {
  const context = await browser.newContext({ viewport: { width: 1280, height: 800 } });
  const page = await context.newPage();
  await signIn(page, TOKENS.ines);
  await page.waitForSelector('#who .badge');
  assert.match(await page.textContent('#who'), /ines · instructor/);
  await page.goto(`${server.url}/#/sessions`);
  await page.waitForSelector(`tr[data-session="${ids.ana}"]`);
  await page.waitForSelector(`tr[data-session="${ids.ben}"]`);
  assert.match(await page.textContent(`tr[data-session="${ids.ben}"]`), /live/);
  await page.screenshot({ path: join(outDir, 'instructor-sessions.png') });
  // Sign out forgets the token.
  await page.click('#who button');
  await page.waitForSelector('input[name=token]');
  assert.equal(await page.evaluate(() => localStorage.getItem('drivecoach.token')), null);
  await context.close();
});
