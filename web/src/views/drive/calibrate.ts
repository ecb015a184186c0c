//! The gamepad / wheel panel and its calibration dialog: centre, full left,
//! full right (finds the steering axis by which one moved), then optionally
//! the throttle and brake pedals. Calibrations are kept per device id in
//! localStorage.

import { makeAxisCalibration, mostMovedAxis, type PedalCalibration } from '../../lib/calibration';
import { h, setChildren } from '../../lib/dom';
import { DEFAULT_GAMEPAD, WHEEL_RANGE_MAX_DEG, WHEEL_RANGE_MIN_DEG, wheelRangeOf, type GamepadSetup } from '../../lib/input';

const KEY = 'drivecoach.gamepad.';

export function loadGamepadSetup(id: string): GamepadSetup | null {
  try {
    const raw = localStorage.getItem(KEY + id);
    return raw ? (JSON.parse(raw) as GamepadSetup) : null;
  } catch {
    return null;
  }
}

function saveGamepadSetup(id: string, s: GamepadSetup): void {
  localStorage.setItem(KEY + id, JSON.stringify(s));
}

export function connectedPads(): Gamepad[] {
  const list = navigator.getGamepads ? navigator.getGamepads() : [];
  return Array.from(list).filter((p): p is Gamepad => p != null && p.connected);
}

/** Describes the setup used for a pad: its calibration or the standard mapping. */
export function setupFor(pad: Gamepad): { setup: GamepadSetup; calibrated: boolean } {
  const saved = loadGamepadSetup(pad.id);
  return saved ? { setup: saved, calibrated: true } : { setup: DEFAULT_GAMEPAD, calibrated: false };
}

export function gamepadPanel(onCalibrated?: (pad: Gamepad, s: GamepadSetup) => void): { el: HTMLElement; dispose: () => void } {
  const el = h('div', { class: 'card gamepads' });
  let shown: string | null = null;
  const refresh = () => {
    const pads = connectedPads();
    const key = pads.map((p) => `${p.index}:${p.id}:${loadGamepadSetup(p.id) ? 1 : 0}`).join('|');
    if (key === shown) return;
    shown = key;
    if (pads.length === 0) {
      setChildren(el, h('p', { class: 'muted' }, 'No gamepad or wheel found. Connect one and press a button on it.'));
      return;
    }
    setChildren(
      el,
      pads.map((p) => {
        const { calibrated } = setupFor(p);
        return h('div', { class: 'row pad' },
          h('span', null, h('strong', null, `#${p.index} `), p.id),
          h('span', { class: calibrated ? 'badge ok' : 'badge' }, calibrated ? 'calibrated' : p.mapping === 'standard' ? 'standard mapping (left stick, triggers)' : 'not calibrated'),
          h('button', { type: 'button', class: 'calibrate', onclick: () => calibrate(p.index, (s) => { shown = ''; refresh(); const pad = connectedPads().find((q) => q.index === p.index); if (pad) onCalibrated?.(pad, s); }) }, 'Calibrate'),
        );
      }),
    );
  };
  refresh();
  const timer = setInterval(refresh, 500);
  const onConnect = () => refresh();
  window.addEventListener('gamepadconnected', onConnect);
  window.addEventListener('gamepaddisconnected', onConnect);
  return {
    el,
    dispose: () => {
      clearInterval(timer);
      window.removeEventListener('gamepadconnected', onConnect);
      window.removeEventListener('gamepaddisconnected', onConnect);
    },
  };
}

interface Step {
  title: string;
  text: string;
  optional?: boolean;
}

const STEPS: Step[] = [
  { title: 'Centre', text: 'Let go of the wheel or stick so it rests at the centre, with no pedal pressed. Then press Next.' },
  { title: 'Full left', text: 'Turn the wheel (or push the stick) fully to the LEFT and hold it there. Press Next.' },
  { title: 'Full right', text: 'Turn it fully to the RIGHT and hold it. Press Next.' },
  { title: 'Throttle', text: 'Press the throttle pedal (or right trigger) fully and hold it, then Next. Skip if you will drive with keys or on cruise.', optional: true },
  { title: 'Brake', text: 'Press the brake pedal (or left trigger) fully and hold it, then Next.', optional: true },
];

function calibrate(index: number, done: (s: GamepadSetup) => void): void {
  const read = (): Gamepad | null => connectedPads().find((p) => p.index === index) ?? null;
  const dialog = h('dialog', { class: 'calibration' });
  const title = h('h2');
  const text = h('p');
  const live = h('pre', { class: 'muted axes' });
  const err = h('p', { class: 'error', hidden: true });
  const next = h('button', { type: 'button', class: 'primary next' }, 'Next');
  const skip = h('button', { type: 'button', class: 'skip' }, 'Skip');
  const cancel = h('button', { type: 'button' }, 'Cancel');
  const range = h('input', { name: 'pad_range', type: 'number', min: WHEEL_RANGE_MIN_DEG, max: WHEEL_RANGE_MAX_DEG, step: 10, placeholder: 'a stick' });
  const rangeLabel = h('label', { title: "a wheel's lock-to-lock rotation (a G29: 900): the wheel's true angle then steers; leave empty for a gamepad stick" },
    `Wheel rotation, ° lock to lock (${WHEEL_RANGE_MIN_DEG}–${WHEEL_RANGE_MAX_DEG}; empty for a stick)`, range);
  dialog.append(title, text, live, err, rangeLabel, h('div', { class: 'controls' }, next, skip, cancel));
  document.body.append(dialog);
  dialog.showModal();

  let step = 0;
  let center: number[] = [];
  let steerAxis = -1;
  let left = 0;
  let setup: GamepadSetup = { ...DEFAULT_GAMEPAD };
  const fail = (m: string) => {
    err.textContent = m;
    err.hidden = false;
  };
  const show = () => {
    const s = STEPS[step]!;
    title.textContent = `Calibrate (${step + 1}/${STEPS.length}): ${s.title}`;
    text.textContent = s.text;
    skip.hidden = !s.optional;
    err.hidden = true;
  };
  const poll = setInterval(() => {
    const pad = read();
    live.textContent = pad ? pad.axes.map((a, i) => `axis ${i}: ${a.toFixed(2)}`).join('\n') : 'the device was disconnected';
  }, 100);
  const close = () => {
    clearInterval(poll);
    dialog.close();
    dialog.remove();
  };
  const pedal = (pad: Gamepad, button: number): PedalCalibration | null | 'none' => {
    if (pad.mapping === 'standard' && (pad.buttons[button]?.value ?? 0) > 0.5) return null; // trigger button: no axis needed
    const moved = mostMovedAxis(center.map((v, i) => (i === steerAxis ? pad.axes[i] ?? v : v)), pad.axes);
    if (!moved) return 'none';
    return { axis: moved.axis, released: center[moved.axis] ?? 0, pressed: pad.axes[moved.axis] ?? 0 };
  };
  const advance = (skipStep: boolean) => {
    const pad = read();
    if (!pad) return fail('The device is not connected any more.');
    if (!skipStep) {
      if (step === 0) center = [...pad.axes];
      else if (step === 1) {
        const moved = mostMovedAxis(center, pad.axes);
        if (!moved) return fail('No axis moved. Turn the wheel fully to the left and keep holding it while you press Next.');
        steerAxis = moved.axis;
        left = pad.axes[steerAxis] ?? 0;
      } else if (step === 2) {
        const cal = makeAxisCalibration(steerAxis, center[steerAxis] ?? 0, left, pad.axes[steerAxis] ?? 0);
        if (cal === 'same_values') return fail('Right and left must both be far from the centre. Turn fully to the right.');
        if (cal === 'left_right_same_side') return fail('Right ended on the same side as left. Turn to the other side.');
        setup = { ...setup, steer: cal };
      } else if (step === 3 || step === 4) {
        const p = pedal(pad, step === 3 ? 7 : 6);
        if (p === 'none') return fail('Nothing moved. Press the pedal fully while you press Next, or Skip.');
        setup = step === 3 ? { ...setup, throttle: p } : { ...setup, brake: p };
      }
    }
    step++;
    if (step >= STEPS.length) {
      setup = { ...setup, range_deg: wheelRangeOf(range.value) };
      saveGamepadSetup(pad.id, setup);
      close();
      done(setup);
    } else show();
  };
  next.addEventListener('click', () => advance(false));
  skip.addEventListener('click', () => advance(true));
  cancel.addEventListener('click', close);
  dialog.addEventListener('cancel', () => clearInterval(poll));
  show();
}
