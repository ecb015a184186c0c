//! Driving a session: the course (the followed top-down scene or the
//! driver's-eye view, switched with V), the wheel widget, the HUD; keyboard, pointer and gamepad input sent at 30 Hz over the session's
//! WebSocket; rumble scaled to the guidance torque; start/pause/reset/finish
//! and the end-of-run summary; the engine, tyre and cue sounds (M mutes,
//! `cockpit-sound.ts`). The scene draws the session's served geometry
//! (kept from the create response, else `GET /api/sessions/{id}/geometry`,
//! and refreshed by the WebSocket's `meta` frame).

import { errorText, sessionSocketUrl } from '../../api/client';
import { getExpertPath, getGeometry, getSession, sessionGone } from '../../api/sessions';
import type { ClientMsg, Event as RunEvent, Geometry, SessionInfo, SessionSettings, SummaryRecord, TickRecord } from '../../api/types';
import { ReconnectingSocket, connLabel, type ConnState } from '../../api/ws';
import { h, errorBox } from '../../lib/dom';
import { rumbleFor } from '../../lib/haptics';
import { DriverControls, KEY_STEER_RATES_DEGPS } from '../../lib/input';
import { MUTE_TOGGLE_KEY, VIEW_TOGGLE_KEY, loadKeyRate, saveKeyRate } from '../../lib/prefs';
import { FrameInterpolator } from '../../lib/interp';
import { poseOfTick } from '../../lib/replay';
import { rearShareOf } from '../../lib/sound';
import { degFromRad, fmt, radFromDeg } from '../../lib/units';
import { WheelRenderer } from '../../render/wheel';
import type { Cleanup } from '../../router';
import { CourseView } from '../course-view';
import { gamepadPanel, connectedPads, setupFor } from './calibrate';
import { CockpitSound } from './cockpit-sound';
import { Hud, WheelReadouts, modeLabel, wheelLegend } from './hud';
import { summaryDialog } from './summary';
import { physicalDrive } from '../../wheel/drive';

type ControlCommand = Extract<ClientMsg, { type: 'control' }>['command'];

/** Why the session paused, in words (the `reason` of a status frame). */
const PAUSE_REASONS: Record<string, string> = {
  pause: 'press Start or Space to go on',
  watchdog: 'no input from this browser for half a second (tab in the background?): press Start to go on',
  disconnected: 'the connection dropped: press Start to go on',
  resumed: 'press Start or Space to go on',
};

/** Input is sent every control tick. */
const INPUT_PERIOD_MS = 1000 / 30;
/** Default torque limit (DESIGN.md) if the resolved guidance had no envelope. */
const DEFAULT_TORQUE_MAX_NM = 3;

/** The pose to draw of a tick. */
export const poseOf = poseOfTick;

/** The guidance torque limit in force, N·m (for the wheel widget's scale and the rumble). */
export function torqueMaxOf(settings: SessionSettings): number {
  return settings.guidance.envelope?.torque_max_nm ?? DEFAULT_TORQUE_MAX_NM;
}

export async function sessionView(root: HTMLElement, id: string): Promise<Cleanup | void> {
  // Asked for at once: it is needed as soon as the session turns out to be live.
  const geometryP = getGeometry(id);
  geometryP.catch(() => undefined);
  let info: SessionInfo;
  try {
    info = await getSession(id);
  } catch (e) {
    root.append(h('h1', null, 'Drive'), errorBox(`Could not open session ${id}: ${errorText(e)}`), h('p', null, h('a', { href: '#/drive' }, 'Set up a new session')));
    return;
  }
  if (!info.live || info.state === 'finished' || info.state === 'aborted') {
    root.append(h('h1', null, 'Drive'), h('p', null, `This session is ${info.state}. `, h('a', { href: `#/sessions/${id}` }, 'Open its review'), ' or ', h('a', { href: '#/drive' }, 'drive a new one'), '.'));
    return;
  }
  let geometry: Geometry;
  try {
    geometry = await geometryP;
  } catch (e) {
    root.append(errorBox(`Could not load the course: ${errorText(e)}`));
    return;
  }
  const torqueMax = torqueMaxOf(info.settings);

  // --- DOM
  const wheelCanvas = h('canvas', { class: 'wheel-canvas', 'aria-label': 'steering wheel' });
  const hud = new Hud(modeLabel(info));
  const conn = h('span', { class: 'conn connecting', 'data-conn': 'connecting' }, 'connecting…');
  const btn = (label: string, cls: string, command: ControlCommand) =>
    h('button', { type: 'button', class: cls, 'data-command': command, onclick: () => control(command) }, label);
  const startBtn = btn('Start', 'primary', 'start');
  const pauseBtn = btn('Pause', '', 'pause');
  const resetBtn = btn('Reset', '', 'reset');
  const finishBtn = btn('Finish', 'danger', 'finish');
  const handsOff = h('input', { type: 'checkbox', name: 'hands_off' });
  // A fixed width: the row must not reflow when the source changes (a drag
  // that starts on the keyboard would move the wheel under the pointer).
  const source = h('span', { class: 'badge', 'data-k': 'source', style: 'display:inline-block;min-width:5.6em;text-align:center' }, 'keyboard');
  const messages = h('div', { class: 'toast' });
  const read = new WheelReadouts(true);
  const keyRate = h('select', { name: 'key_rate', title: 'how fast ← and → turn the wheel' },
    ...KEY_STEER_RATES_DEGPS.map((v) => h('option', { value: String(v) }, `${v} °/s`)));
  keyRate.value = String(loadKeyRate());
  const sceneWrap = h('div', { class: 'scene-wrap' }, hud.el, hud.banner);
  const view = new CourseView(sceneWrap, geometry);
  const sceneCanvas = view.sceneCanvas;
  // The expert's path as a ghost on the road of the driver's-eye view: asked for the first time it is wanted.
  const ghost = h('input', { type: 'checkbox', name: 'ghost' });
  const setGhost = async (on: boolean) => {
    ghost.checked = on;
    if (!on) return view.setGhost(null);
    try {
      const p = await getExpertPath(id);
      if (ghost.checked) view.setGhost(p.points);
    } catch (e) {
      ghost.checked = false;
      say(`No expert path: ${errorText(e)}`);
    }
  };
  ghost.addEventListener('change', () => void setGhost(ghost.checked));

  const pad = gamepadPanel((p, s) => controls.useGamepad(p.index, s));
  const sound = new CockpitSound(rearShareOf(geometry.car));
  // A force-feedback wheel (WebHID): its angle is the wheel's, guidance runs beside it.
  const physical = info.settings.wheel === 'physical' ? physicalDrive((text) => say(text)) : null;

  root.append(
    h('div', { class: 'controls' },
      h('strong', null, `${info.trainee} · ${info.course}`),
      startBtn, pauseBtn, resetBtn, finishBtn,
      h('label', { style: 'flex-direction:row;align-items:center' }, handsOff, ' hands off (H)'),
      h('span', null, 'steering: ', source),
      h('label', { style: 'flex-direction:row;align-items:center;gap:0.3rem', title: 'keys: ← → steer, the wheel holds where you leave it; C centres' }, 'keys ', keyRate),
      view.toggleButton,
      sound.button,
      h('label', { style: 'flex-direction:row;align-items:center', title: "the path the expert d1 drives on this course at this session's speed, on the road" }, ghost, ' ghost (G)'),
      conn,
      h('a', { href: `#/live/${id}`, target: '_blank', class: 'muted' }, 'viewer link'),
    ),
    h('div', { class: 'drive-grid' },
      sceneWrap,
      h('div', { class: 'side' },
        physical?.el,
        h('div', { class: 'card' }, wheelCanvas,
          wheelLegend(),
          read.el,
        ),
        pad.el,
      ),
    ),
    messages,
  );

  const wheel = new WheelRenderer(wheelCanvas);
  const interp = new FrameInterpolator();
  const controls = new DriverControls();
  controls.keyRate_radps = radFromDeg(Number(keyRate.value));
  keyRate.addEventListener('change', () => {
    saveKeyRate(Number(keyRate.value));
    controls.keyRate_radps = radFromDeg(Number(keyRate.value));
    keyRate.blur(); // back to the keys
  });
  let latest: TickRecord | null = null;
  let sessionState: string = info.state;
  let ended = false;
  let connected = false;
  let rumbleRequests = 0;

  const say = (text: string) => {
    const el = errorBox(text);
    messages.append(el);
    setTimeout(() => el.remove(), 6000);
  };

  const setState = (s: string, reason?: string | null) => {
    sessionState = s;
    startBtn.disabled = ended || s === 'running';
    pauseBtn.disabled = ended || s !== 'running';
    resetBtn.disabled = ended;
    finishBtn.disabled = ended;
    root.dataset.sessionState = s;
    sound.setRunning(!ended && s === 'running');
    if (ended) hud.setBanner('Finished');
    else if (s === 'running') hud.setBanner(null);
    else if (s === 'paused') hud.setBanner('Paused', PAUSE_REASONS[reason ?? ''] ?? 'press Start or Space to go on');
    else hud.setBanner('Ready', 'press Start or Space, then steer');
  };
  setState(sessionState);

  const onEvents = (events: RunEvent[]) => {
    for (const ev of events) {
      if (ev.kind === 'cone_hit') view.markHit(ev.cone);
    }
  };

  const onSummary = (summary: SummaryRecord) => {
    ended = true;
    setState('finished');
    sock.close('session finished');
    document.body.append(summaryDialog(id, summary));
  };

  const sock = new ReconnectingSocket(() => sessionSocketUrl(id), {
    onState: (s: ConnState) => {
      connected = s.kind === 'open';
      sound.setConnected(connected);
      physical?.connection(connected);
      conn.className = `conn ${s.kind}`;
      conn.dataset.conn = s.kind;
      conn.textContent = ended && s.kind === 'closed' ? 'session over' : connLabel(s);
      if (!ended && s.kind === 'waiting') hud.setBanner('Reconnecting…', connLabel(s));
      else if (!ended && s.kind === 'open') setState(sessionState);
      // While reconnecting, ask whether the session still exists: a server
      // restart ends live sessions, and retrying would never help.
      if (s.kind === 'waiting' && (s.attempt === 1 || s.attempt % 3 === 0) && !ended) void checkStillLive();
    },
    messages: {
      state: (msg) => {
        const t = msg.tick;
        if (latest && t.time_s < latest.time_s) view.reset(); // reset: time went back
        latest = t;
        interp.push(t.time_s, poseOf(t), performance.now());
        onEvents(t.events);
        physical?.guidance(msg.guidance);
        hud.setUntrained(msg.untrained_speed);
        hud.update({ speed_mps: t.car.speed_mps, speed_command_mps: t.input.speed_command_mps, lap_time_s: msg.lap_time_s, cones_hit: msg.cones_hit, authority: t.authority });
        if (msg.session_state !== sessionState) setState(msg.session_state);
        sound.onFrame(t, msg.cones_hit);
      },
      status: (msg) => setState(msg.session_state, msg.reason),
      meta: (msg) => view.setGeometry(msg.geometry),
      summary: (msg) => onSummary(msg.summary),
      error: (msg) => say(`Server: ${msg.message} (${msg.code})`),
    },
  });

  let checking = false;
  async function checkStillLive(): Promise<void> {
    if (checking || ended) return;
    checking = true;
    const g = await sessionGone(id);
    checking = false;
    if (!g?.gone || ended) return;
    ended = true;
    sock.close(g.why);
    setState(g.state ?? 'aborted');
    hud.setBanner('Session over', g.why);
    messages.append(h('p', { class: 'error', role: 'alert' }, `${g.why} (the server was restarted, or the session ended while you were away). `,
      h('a', { href: `#/sessions/${id}` }, 'Open its review'), ' or ', h('a', { href: '#/drive' }, 'start a new one'), '.'));
  }

  function control(command: ControlCommand): void {
    const msg: ClientMsg = { type: 'control', command };
    if (!sock.send(msg)) say('Not connected to the server: the command was not sent.');
    if (command === 'reset') {
      view.reset();
      interp.clear();
    }
  }

  // --- input: keyboard, pointer, gamepad
  const isTyping = (t: EventTarget | null) => t instanceof HTMLInputElement || t instanceof HTMLSelectElement || t instanceof HTMLTextAreaElement;
  const onKeyDown = (e: KeyboardEvent) => {
    if (isTyping(e.target) || e.repeat && !e.code.startsWith('Arrow')) return;
    if (e.code === 'Space') {
      e.preventDefault();
      control(sessionState === 'running' ? 'pause' : 'start');
      return;
    }
    if (e.code === VIEW_TOGGLE_KEY) {
      view.toggle();
      return;
    }
    if (e.code === MUTE_TOGGLE_KEY) {
      sound.toggle();
      return;
    }
    if (e.code === 'KeyG') {
      void setGhost(!ghost.checked);
      return;
    }
    if (e.code === 'KeyH') {
      handsOff.checked = !handsOff.checked;
      controls.setHandsOff(handsOff.checked);
      return;
    }
    if (controls.keyDown(e.code)) {
      e.preventDefault();
      if (handsOff.checked && (e.code === 'ArrowLeft' || e.code === 'ArrowRight' || e.code === 'KeyA' || e.code === 'KeyD' || e.code === 'KeyC')) handsOff.checked = false;
    }
  };
  const onKeyUp = (e: KeyboardEvent) => controls.keyUp(e.code);
  const onBlur = () => controls.releaseAll();
  window.addEventListener('keydown', onKeyDown);
  window.addEventListener('keyup', onKeyUp);
  window.addEventListener('blur', onBlur);
  handsOff.addEventListener('change', () => controls.setHandsOff(handsOff.checked));

  // Dragging the wheel: the hand follows the pointer, unwrapped so it can turn past ±180°.
  let drag: { last: number; angle: number } | null = null;
  wheelCanvas.addEventListener('pointerdown', (e) => {
    wheelCanvas.setPointerCapture(e.pointerId);
    const a = wheel.pointerAngle(e.offsetX, e.offsetY);
    // The hand takes the wheel where it is when it was off it; otherwise the
    // drag goes on from the hand's angle here, not the server's echo of it
    // (a tick or more old).
    const grabbed = controls.source === 'hands_off' ? latest?.wheel.angle_rad : undefined;
    drag = { last: a, angle: grabbed ?? controls.handAngle };
    handsOff.checked = false;
    controls.setPointerAngle(drag.angle);
  });
  wheelCanvas.addEventListener('pointermove', (e) => {
    if (!drag) return;
    const a = wheel.pointerAngle(e.offsetX, e.offsetY);
    let d = a - drag.last;
    if (d > Math.PI) d -= 2 * Math.PI;
    if (d < -Math.PI) d += 2 * Math.PI;
    drag.last = a;
    drag.angle += d;
    controls.setPointerAngle(drag.angle);
  });
  const endDrag = () => (drag = null);
  wheelCanvas.addEventListener('pointerup', endDrag);
  wheelCanvas.addEventListener('pointercancel', endDrag);
  wheelCanvas.addEventListener('dblclick', () => controls.setPointerAngle(0));

  // Use a saved calibration for the first pad.
  const first = connectedPads()[0];
  if (first) {
    const { setup, calibrated } = setupFor(first);
    if (calibrated) controls.useGamepad(first.index, setup);
    else controls.gamepad = setup;
  }

  let lastInput = performance.now();
  const inputTimer = setInterval(() => {
    const now = performance.now();
    const dt = Math.min(0.1, (now - lastInput) / 1000);
    lastInput = now;
    const pads = navigator.getGamepads ? Array.from(navigator.getGamepads()) : [];
    controls.update(dt, pads);
    source.textContent = controls.source.replace('_', ' ');
    const input = physical ? physical.input(controls.throttle, controls.brake) : controls.message();
    if (connected && !ended && input) sock.send(input);
    // Haptics: rumble with the size of the guidance torque while running.
    if (latest && sessionState === 'running' && controls.gamepadIndex != null) {
      const padNow = pads[controls.gamepadIndex];
      const effect = rumbleFor(latest.wheel.guidance_torque_nm, torqueMax);
      if (padNow?.vibrationActuator && effect) {
        rumbleRequests++;
        wheelCanvas.dataset.rumble = String(rumbleRequests);
        padNow.vibrationActuator.playEffect('dual-rumble', effect).catch(() => undefined);
      }
    }
    read.throttle.textContent = fmt(controls.throttle, 2);
    read.brake.textContent = fmt(controls.brake, 2);
  }, INPUT_PERIOD_MS);

  // --- drawing at the display rate
  // Drawing rate and how many of the frames showed a new pose (interpolated
  // between the 30 Hz state frames), per second, for tests and tooling.
  let raf = 0;
  let fpsWindow = { t0: performance.now(), frames: 0, poses: 0, lastX: NaN };
  const frame = () => {
    raf = requestAnimationFrame(frame);
    const now = performance.now();
    const pose = interp.sample(now);
    fpsWindow.frames++;
    if (pose && pose.x_m !== fpsWindow.lastX) {
      fpsWindow.poses++;
      fpsWindow.lastX = pose.x_m;
    }
    if (now - fpsWindow.t0 >= 1000) {
      const s = (now - fpsWindow.t0) / 1000;
      sceneCanvas.dataset.fps = (fpsWindow.frames / s).toFixed(0);
      sceneCanvas.dataset.posesPerS = (fpsWindow.poses / s).toFixed(0);
      fpsWindow = { t0: now, frames: 0, poses: 0, lastX: fpsWindow.lastX };
    }
    view.draw(pose, latest?.car.road_wheel_angle_rad ?? 0);
    const hand = pose?.hand_angle_rad ?? null;
    const v = {
      wheel_angle_rad: pose?.wheel_angle_rad ?? 0,
      hand_angle_rad: controls.source === 'hands_off' ? null : hand,
      expert_angle_rad: pose?.expert_angle_rad ?? null,
      guidance_torque_nm: pose?.guidance_torque_nm ?? 0,
      torque_max_nm: torqueMax,
    };
    wheel.draw(v);
    wheelCanvas.dataset.wheelDeg = degFromRad(v.wheel_angle_rad).toFixed(1);
    wheelCanvas.dataset.torqueNm = v.guidance_torque_nm.toFixed(3);
    if (pose) {
      sceneCanvas.dataset.carX = pose.x_m.toFixed(2);
      sceneCanvas.dataset.carY = pose.y_m.toFixed(2);
    }
    read.update({ ...v, hand_angle_rad: hand });
    physical?.draw();
  };
  raf = requestAnimationFrame(frame);

  return () => {
    cancelAnimationFrame(raf);
    view.dispose();
    clearInterval(inputTimer);
    window.removeEventListener('keydown', onKeyDown);
    window.removeEventListener('keyup', onKeyUp);
    window.removeEventListener('blur', onBlur);
    pad.dispose();
    sound.dispose();
    physical?.dispose();
    sock.close('left the page');
    document.querySelectorAll('dialog.summary').forEach((d) => d.remove());
  };
}
