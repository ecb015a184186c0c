// Test harness: starts the real `drivecoach serve` on a free loopback port
// with a fresh data dir, and Debian's Chromium through playwright-core (no
// browser download). Environment:
//   DRIVECOACH_BIN  server binary (default ../target/release/drivecoach)
//   CHROMIUM        browser binary (default /usr/bin/chromium, the Debian package)
//   E2E_OUT         artifacts dir for screenshots (default ../out/e2e)
import { spawn } from 'node:child_process';
import { mkdtempSync, mkdirSync, rmSync, existsSync } from 'node:fs';
import { createServer } from 'node:net';
import { tmpdir } from 'node:os';
import { dirname, join, resolve } from 'node:path';
import { fileURLToPath } from 'node:url';
import { after, before } from 'node:test';
import { chromium } from 'playwright-core';

const here = dirname(fileURLToPath(import.meta.url));
export const webDir = resolve(here, '..');
export const repoDir = resolve(webDir, '..');
export const outDir = resolve(process.env.E2E_OUT ?? join(repoDir, 'out/e2e'));

function freePort() {
  return new Promise((ok, fail) => {
    const s = createServer();
    s.unref();
    s.on('error', fail);
    s.listen(0, '127.0.0.1', () => {
      const { port } = s.address();
      s.close(() => ok(port));
    });
  });
}

async function waitHealthy(url, proc, timeoutMs = 30000) {
  const t0 = Date.now();
  while (Date.now() - t0 < timeoutMs) {
    if (proc.exitCode != null) throw new Error(`the server exited with ${proc.exitCode} before it was healthy`);
    try {
      const r = await fetch(`${url}/healthz`);
      if (r.ok) return;
    } catch {
      /* not listening yet */
    }
    await new Promise((r) => setTimeout(r, 100));
  }
  throw new Error(`the server did not answer ${url}/healthz within ${timeoutMs} ms`);
}

/**
 * Starts the server; returns { url, port, dataDir, stop, logs }. `opts.port`
 * and `opts.dataDir` restart a server where an earlier one ran; `stop({ keepData: true })` keeps the data dir.
 */
export async function startServer(extraArgs = [], opts = {}) {
  const bin = process.env.DRIVECOACH_BIN ?? join(repoDir, 'target/release/drivecoach');
  if (!existsSync(bin)) throw new Error(`no server binary at ${bin}: run \`cargo build --release\``);
  if (!existsSync(join(webDir, 'dist/index.html'))) throw new Error('web/dist is missing: run `npm run build` first');
  const dataDir = opts.dataDir ?? mkdtempSync(join(tmpdir(), 'drivecoach-e2e-'));
  const port = opts.port ?? (await freePort());
  const url = `http://127.0.0.1:${port}`;
  const logs = [];
  const proc = spawn(bin, ['serve', '--addr', `127.0.0.1:${port}`, '--data-dir', dataDir, '--web-dir', join(webDir, 'dist'), ...extraArgs], {
    cwd: repoDir,
    stdio: ['ignore', 'pipe', 'pipe'],
    env: { ...process.env, RUST_LOG: process.env.RUST_LOG ?? 'info' },
  });
  // Never leave a server behind, even if the test process dies.
  const reap = () => proc.exitCode == null && proc.kill('SIGKILL');
  process.once('exit', reap);
  proc.stdout.on('data', (d) => logs.push(String(d)));
  proc.stderr.on('data', (d) => logs.push(String(d)));
  await waitHealthy(url, proc);
  return {
    url,
    port,
    dataDir,
    logs,
    /** The server's process id (to pause it with SIGSTOP in a test). */
    pid: proc.pid,
    /** SIGTERM (graceful) or, with `crash: true`, SIGKILL. */
    async stop({ keepData = false, crash = false } = {}) {
      if (proc.exitCode == null) {
        proc.kill(crash ? 'SIGKILL' : 'SIGTERM');
        await new Promise((r) => {
          const t = setTimeout(() => { proc.kill('SIGKILL'); r(); }, 10000);
          proc.once('exit', () => { clearTimeout(t); r(); });
          if (proc.exitCode != null) { clearTimeout(t); r(); }
        });
      }
      if (!keepData) rmSync(dataDir, { recursive: true, force: true });
    },
  };
}

/** Flags that keep Chromium off the (closed) network and quiet. */
const CHROMIUM_ARGS = ['--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run', '--disable-background-networking', '--disable-component-update', '--disable-sync'];

/** Debian's Chromium, headless, with a fresh profile (playwright-core makes a new empty user-data-dir per launch). */
export async function startBrowser() {
  mkdirSync(outDir, { recursive: true });
  return chromium.launch({ executablePath: process.env.CHROMIUM ?? '/usr/bin/chromium', headless: true, args: CHROMIUM_ARGS });
}

/**
 * Installed before any page script: a standard-mapping gamepad whose axes
 * and buttons the test sets through `window.__pad`, and whose
 * `vibrationActuator.playEffect` records every request.
 */
export function fakeGamepadScript() {
  const state = {
    axes: [0, 0, 0, 0],
    buttons: Array.from({ length: 17 }, () => 0),
    effects: [],
  };
  window.__pad = state;
  const actuator = {
    type: 'dual-rumble',
    effects: ['dual-rumble'],
    playEffect(type, params) {
      state.effects.push({ type, ...params, at: performance.now() });
      return Promise.resolve('complete');
    },
    reset() {
      return Promise.resolve('complete');
    },
  };
  const pad = {
    id: 'drivecoach e2e wheel (STANDARD GAMEPAD)',
    index: 0,
    connected: true,
    mapping: 'standard',
    get timestamp() { return performance.now(); },
    get axes() { return state.axes.slice(); },
    get buttons() { return state.buttons.map((v) => ({ value: v, pressed: v > 0.5, touched: v > 0 })); },
    vibrationActuator: actuator,
    hapticActuators: [],
  };
  Object.defineProperty(Navigator.prototype, 'getGamepads', { configurable: true, value: () => [pad, null, null, null] });
}

export async function poll(fn, { timeoutMs = 10000, intervalMs = 100, what = 'condition' } = {}) {
  const t0 = Date.now();
  let last;
  while (Date.now() - t0 < timeoutMs) {
    last = await fn();
    if (last) return last;
    await new Promise((r) => setTimeout(r, intervalMs));
  }
  throw new Error(`timed out after ${timeoutMs} ms waiting for ${what} (last: ${JSON.stringify(last)})`);
}

/** Collects the page's uncaught errors and console errors, for a test to assert empty. */
export function watch(page) {
  const errors = [];
  page.on('pageerror', (e) => errors.push(`pageerror: ${e.message}`));
  page.on('console', (m) => m.type() === 'error' && errors.push(`console: ${m.text()}`));
  return errors;
}

/** The browser context most tests use: a desktop window at device scale 1. */
export const DESKTOP = { viewport: { width: 1400, height: 900 }, deviceScaleFactor: 1 };

/**
 * The usual rig of a test file: a server and a browser started before its
 * tests and stopped after them, and with `context` (options of
 * `browser.newContext`) a context too, with `initScript` added to it.
 * `set` receives `{ server, browser, context }` once they are up, and is
 * awaited: node:test starts a file's top-level `before` hooks without
 * waiting for the one before, so what needs the rig goes in `set`.
 */
export function useRig(set, { context = null, initScript = null } = {}) {
  const rig = { server: null, browser: null, context: null };
  before(async () => {
    rig.server = await startServer();
    rig.browser = await startBrowser();
    if (context) {
      rig.context = await rig.browser.newContext(context);
      if (initScript) await rig.context.addInitScript(initScript);
    }
    await set(rig);
  });
  after(async () => {
    await rig.context?.close();
    await rig.browser?.close();
    await rig.server?.stop();
  });
}
