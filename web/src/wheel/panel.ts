//! The session form's wheel choice: the simulated wheel (keyboard, pointer,
//! gamepad) or a force-feedback wheel through WebHID, with its Connect
//! button, the device's name and protocol, the rotation range (default
//! 900°), for a PID wheel its peak torque and force direction, a short test
//! pull, and for a Logitech wheel in compatibility mode the native-mode
//! switch. Where the browser has no WebHID the choice is disabled and the
//! form says why. The wheel's settings are kept in localStorage.

import type { WheelSource } from '../api/types';
import { h, errorBox, setChildren } from '../lib/dom';
import { errorText } from '../api/client';
import { DEFAULT_RANGE_DEG, MAX_RANGE_DEG, MIN_RANGE_DEG, sanitizeRange } from './axis';
import { chooseWheel, connectedWheel, DEFAULT_SETTINGS, onWheelChange, setConnectedWheel, switchToNativeMode, WheelDevice, WheelError, type WheelSettings } from './device';
import type { HIDDevice } from './hid-types';
import { webHid } from './hid-types';
import { LG4FF_MODELS } from './lg4ff';
import { STOP_KEY } from './ffb';

const SETTINGS_KEY = 'drivecoach.wheel';
/** The test pull: this fraction of the peak, this long (enough to feel which way it goes, too little to hurt). */
const TEST_PULL_FORCE = 0.15;
const TEST_PULL_MS = 400;

/** Words for a browser without WebHID. */
export const NO_WEBHID =
  'This browser has no WebHID (Firefox and Safari do not implement it), or the page is not served over HTTPS or localhost: use a Chromium-based desktop browser (Chrome, Edge, Opera, Brave) to drive a force-feedback wheel.';

export function loadWheelSettings(): WheelSettings {
  try {
    const raw = JSON.parse(localStorage.getItem(SETTINGS_KEY) ?? '{}') as Partial<WheelSettings>;
    return {
      range_deg: sanitizeRange(Number(raw.range_deg ?? DEFAULT_RANGE_DEG)),
      pid_peak_nm: Number.isFinite(raw.pid_peak_nm) && (raw.pid_peak_nm as number) > 0 ? (raw.pid_peak_nm as number) : DEFAULT_SETTINGS.pid_peak_nm,
      pid_invert: raw.pid_invert === true,
    };
  } catch {
    return { ...DEFAULT_SETTINGS };
  }
}

function saveWheelSettings(s: WheelSettings): void {
  try {
    localStorage.setItem(SETTINGS_KEY, JSON.stringify(s));
  } catch {
    /* storage off: the settings last for this page */
  }
}

export interface WheelChoice {
  /** The "Wheel" select of the form. */
  select: HTMLSelectElement;
  /** The wheel's panel (its card shown when the physical wheel is chosen; a note when the browser has no WebHID). */
  el: HTMLElement;
  source(): WheelSource;
  /** The connected wheel's peak torque, N·m (null: none connected). */
  peakNm(): number | null;
  /** Why the session cannot be created yet (physical wheel chosen, none connected), or null. */
  problem(): string | null;
  dispose(): void;
}

export function wheelChoice(): WheelChoice {
  const hid = webHid();
  const select = h('select', { name: 'wheel' },
    h('option', { value: 'simulated' }, 'Simulated wheel (keyboard, mouse, gamepad)'),
    h('option', { value: 'physical', disabled: !hid }, 'Force-feedback wheel (WebHID)'),
  );
  const settings = loadWheelSettings();
  const status = h('p', { 'data-k': 'wheel-status' }, 'No wheel connected.');
  const msg = h('div');
  const range = h('input', { name: 'wheel_range', type: 'number', min: MIN_RANGE_DEG, max: MAX_RANGE_DEG, step: 10, value: settings.range_deg });
  const peak = h('input', { name: 'wheel_peak_nm', type: 'number', min: 0.5, max: 30, step: 0.1, value: settings.pid_peak_nm });
  const invert = h('input', { name: 'wheel_invert', type: 'checkbox', checked: settings.pid_invert });
  const pidOnly = h('span', { class: 'row', hidden: true },
    h('label', { title: 'the PID class does not report it: the wheel maker states it' }, 'Peak torque, N·m', peak),
    h('label', { style: 'flex-direction:row;align-items:center', title: 'if the test pull goes right, the firmware reads the force direction the other way' }, invert, ' reverse force'),
  );
  const model = h('select', { name: 'wheel_model' }, ...LG4FF_MODELS.filter((m) => m.productId !== 0xc298).map((m) => h('option', { value: String(m.productId) }, m.name)));
  let compatDevice: HIDDevice | null = null;
  const compat = h('span', { class: 'row', hidden: true },
    h('label', null, 'Your wheel', model),
    h('button', { type: 'button', onclick: () => void switchMode() }, 'Switch to native mode'),
  );
  const connectBtn = h('button', { type: 'button', name: 'wheel_connect', onclick: () => void connect() }, 'Connect wheel');
  const testBtn = h('button', { type: 'button', name: 'wheel_test', disabled: true, onclick: () => void testPull() }, 'Test pull (left)');
  const card = h('div', { class: 'card wheel-hid', hidden: true },
    h('h3', null, 'Force-feedback wheel'),
    status,
    h('div', { class: 'row' }, connectBtn, testBtn, h('label', null, 'Rotation range, ° (lock to lock)', range), pidOnly, compat),
    h('p', { class: 'muted' }, `The wheel's steering angle drives the car and guidance pulls on the rim. ${STOP_KEY} or the Stop button on the drive page stops the force at once; hiding the tab, closing it or losing the connection does too.`),
    msg,
  );
  // Without WebHID the choice is disabled, and the form says why.
  const el = h('div', null, hid ? null : h('p', { class: 'muted', 'data-k': 'no-webhid' }, `Force-feedback wheel: ${NO_WEBHID}`), card);
  if (!hid) select.title = NO_WEBHID;

  const current = (): WheelSettings => ({ range_deg: sanitizeRange(Number(range.value)), pid_peak_nm: Number(peak.value) > 0 ? Number(peak.value) : DEFAULT_SETTINGS.pid_peak_nm, pid_invert: invert.checked });
  const show = (w: WheelDevice | null) => {
    testBtn.disabled = !w;
    if (!w) {
      status.textContent = 'No wheel connected.';
      status.className = '';
      return;
    }
    const i = w.info;
    status.className = 'ok';
    status.dataset.protocol = i.protocol;
    setChildren(status, h('strong', null, i.name), ` · ${i.protocol} · peak ${i.peak_nm.toFixed(1)} N·m · range ${i.range_deg}°`);
    pidOnly.hidden = i.protocol !== 'HID PID';
    compat.hidden = true;
  };
  const sync = () => (card.hidden = select.value !== 'physical');
  select.addEventListener('change', sync);
  sync();
  show(connectedWheel());
  const unsubscribe = onWheelChange(show);

  const onSettings = async () => {
    const s = current();
    range.value = String(s.range_deg);
    saveWheelSettings(s);
    const w = connectedWheel();
    if (!w) return;
    w.updateSettings(s);
    try {
      await w.setRange(s.range_deg);
    } catch (e) {
      msg.replaceChildren(errorBox(`Could not set the range: ${errorText(e)}`));
    }
    show(w);
  };
  for (const input of [range, peak, invert]) input.addEventListener('change', () => void onSettings());

  async function connect(): Promise<void> {
    msg.replaceChildren();
    if (!hid) return;
    let dev: HIDDevice | null = null;
    try {
      dev = await chooseWheel(hid);
      if (!dev) return;
      const old = connectedWheel();
      if (old && old.dev !== dev) await old.close();
      setConnectedWheel(await WheelDevice.open(dev, current()));
    } catch (e) {
      if (e instanceof WheelError && e.compatibilityMode) {
        compatDevice = dev;
        compat.hidden = false;
      }
      msg.replaceChildren(errorBox(e instanceof WheelError ? e.message : `Could not open the wheel: ${errorText(e)}`));
    }
  }

  async function switchMode(): Promise<void> {
    const m = LG4FF_MODELS.find((x) => String(x.productId) === model.value);
    if (!compatDevice || !m) return;
    try {
      await switchToNativeMode(compatDevice, m);
      compat.hidden = true;
      msg.replaceChildren(h('p', { class: 'ok' }, `Sent the native-mode switch: the wheel restarts as a ${m.name}. Press Connect wheel again and choose it.`));
    } catch (e) {
      msg.replaceChildren(errorBox(`Could not switch the mode: ${errorText(e)}`));
    }
  }

  async function testPull(): Promise<void> {
    const w = connectedWheel();
    if (!w) return;
    try {
      await w.sendForce(TEST_PULL_FORCE);
      await new Promise((r) => setTimeout(r, TEST_PULL_MS));
    } finally {
      await w.sendForce(0).catch(() => undefined);
    }
  }

  return {
    select,
    el,
    source: () => (select.value === 'physical' ? 'physical' : 'simulated'),
    peakNm: () => connectedWheel()?.info.peak_nm ?? null,
    problem: () => (select.value === 'physical' && !connectedWheel() ? 'Connect the force-feedback wheel first (or choose the simulated wheel).' : null),
    dispose: unsubscribe,
  };
}
