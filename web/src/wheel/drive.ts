//! The drive page's part for a physical-wheel session: finds the wheel the
//! form connected (or one the page was allowed before, or asks with a
//! Connect button), runs the force loop (`ffb.ts`) while the page is open,
//! gives the page the `input` frame with the measured angle, and shows the
//! force being sent (a bar, left = pull left) with the Stop / Resume button.
//!
//! The page keeps its socket and its 30 Hz input timer; it hands this every
//! frame's `guidance`, the socket's open/closed state, and asks it for the
//! input frame and for a redraw.

import type { ClientMsg, GuidanceStream } from '../api/types';
import { errorText } from '../api/client';
import { h } from '../lib/dom';
import { WHEEL_COLORS } from '../render/wheel';
import { chooseWheel, connectedWheel, knownWheel, onWheelChange, setConnectedWheel, WheelDevice, WheelError } from './device';
import { ForceLoop, STOP_KEY, type StopReason } from './ffb';
import { webHid } from './hid-types';
import { loadWheelSettings, NO_WEBHID } from './panel';

type InputMessage = Extract<ClientMsg, { type: 'input' }>;

export interface PhysicalDrive {
  el: HTMLElement;
  /** The input frame for this tick (null while no angle has been read). */
  input(throttle: number, brake: number): InputMessage | null;
  /** A `state` frame's `guidance`. */
  guidance(g: GuidanceStream | null | undefined): void;
  /** The session's socket opened (true) or dropped (false). */
  connection(open: boolean): void;
  /** Redraws the force bar (from the page's animation frame). */
  draw(): void;
  dispose(): void;
}

const STOP_WORDS: Record<StopReason, string> = {
  socket: 'no connection to the server',
  hidden: 'the tab is hidden',
  button: 'stopped',
  key: `stopped (${STOP_KEY})`,
  page: 'leaving the page',
};

export function physicalDrive(say: (text: string) => void): PhysicalDrive {
  const hid = webHid();
  const name = h('strong', { 'data-k': 'wheel-device' }, 'no wheel');
  const fill = h('i', { style: 'position:absolute;top:0;bottom:0;left:50%;width:0' });
  const bar = h('div', {
    class: 'force-bar',
    title: 'force sent to the wheel: left of centre pulls left',
    style: 'position:relative;height:0.8rem;background:var(--panel-2);border:1px solid var(--line);border-radius:4px;margin:0.4rem 0;overflow:hidden',
  }, h('b', { style: 'position:absolute;left:50%;top:0;bottom:0;width:1px;background:var(--muted)' }), fill);
  const readout = h('span', { class: 'muted', 'data-k': 'force' }, '0.00 N·m');
  const state = h('span', { class: 'badge', 'data-k': 'force-state' }, 'not connected');
  const stopBtn = h('button', { type: 'button', class: 'danger', name: 'force_stop', onclick: () => loop?.stop('button') }, `Stop force (${STOP_KEY})`);
  const resumeBtn = h('button', { type: 'button', name: 'force_resume', hidden: true, onclick: () => loop?.resumeUser() }, 'Resume force');
  const connectBtn = h('button', { type: 'button', name: 'wheel_connect', hidden: true, onclick: () => void connect(true) }, 'Connect wheel');
  const el = h('div', { class: 'card physical-wheel' },
    h('div', { class: 'row', style: 'justify-content:space-between;align-items:center' }, name, state),
    bar,
    h('div', { class: 'row', style: 'align-items:center' }, readout, stopBtn, resumeBtn, connectBtn),
    hid ? null : h('p', { class: 'error' }, NO_WEBHID),
  );

  let loop: ForceLoop | null = null;
  let wheel: WheelDevice | null = null;
  let socketOpen = false;

  const showStops = (stops: StopReason[]) => {
    const user = stops.includes('button') || stops.includes('key');
    resumeBtn.hidden = !user;
    stopBtn.hidden = user;
    state.textContent = stops.length ? STOP_WORDS[stops[0] as StopReason] : 'force on';
    state.className = stops.length ? 'badge' : 'badge ok';
    bar.dataset.stops = stops.join(' ');
  };

  const attach = (w: WheelDevice | null) => {
    if (w === wheel) return;
    loop?.dispose();
    loop = null;
    wheel = w;
    connectBtn.hidden = !!w || !hid;
    if (!w) {
      name.textContent = 'no wheel';
      state.textContent = 'not connected';
      return;
    }
    const i = w.info;
    name.textContent = `${i.name} · ${i.protocol} · ${i.range_deg}°`;
    loop = new ForceLoop(w, (e) => say(`Wheel: ${errorText(e)}`));
    loop.onStops = showStops;
    loop.start();
    if (!socketOpen) loop.stop('socket');
    showStops(loop.status().stops);
  };

  async function connect(gesture: boolean): Promise<void> {
    if (!hid) return;
    try {
      const dev = gesture ? await chooseWheel(hid) : await knownWheel(hid);
      if (!dev) return;
      setConnectedWheel(await WheelDevice.open(dev, loadWheelSettings()));
    } catch (e) {
      say(e instanceof WheelError ? e.message : `Could not open the wheel: ${errorText(e)}`);
    }
  }

  const unsubscribe = onWheelChange(attach);
  const onDisconnect = (ev: { device: unknown }) => {
    if (wheel && ev.device === wheel.dev) {
      say('The wheel was disconnected.');
      setConnectedWheel(null);
    }
  };
  hid?.addEventListener('disconnect', onDisconnect);
  attach(connectedWheel());
  if (!connectedWheel()) void connect(false);

  return {
    el,
    input(throttle, brake) {
      const a = wheel?.angle_rad;
      return a != null && Number.isFinite(a) ? { type: 'input', wheel_angle_rad: a, throttle, brake } : null;
    },
    guidance(g) {
      loop?.receive(g);
    },
    connection(open) {
      socketOpen = open;
      if (open) loop?.resume('socket');
      else loop?.stop('socket');
    },
    draw() {
      const s = loop?.status();
      const f = s?.force ?? 0;
      fill.style.left = f >= 0 ? `${50 - 50 * f}%` : '50%';
      fill.style.width = `${50 * Math.abs(f)}%`;
      fill.style.background = f >= 0 ? WHEEL_COLORS.pullLeft : WHEEL_COLORS.pullRight;
      readout.textContent = `${(s?.torque_nm ?? 0).toFixed(2)} N·m`;
      bar.dataset.force = f.toFixed(4);
      bar.dataset.torqueNm = (s?.torque_nm ?? 0).toFixed(4);
      bar.dataset.lawNm = (s?.law_nm ?? 0).toFixed(4);
      bar.dataset.steps = String(s?.steps ?? 0);
      bar.dataset.sent = String(s?.sent ?? 0);
    },
    dispose() {
      unsubscribe();
      hid?.removeEventListener('disconnect', onDisconnect);
      loop?.dispose();
      loop = null;
    },
  };
}
