//! Watching a running session as a viewer: the same scene, wheel widget and
//! HUD as the driver sees, read-only, from the viewer WebSocket (latest
//! frame only). The scene draws the session's served geometry
//! (`GET /api/sessions/{id}/geometry`, refreshed by the WebSocket's `meta`
//! frame).

import { errorText, sessionSocketUrl } from '../api/client';
import { getGeometry, getSession, sessionGone } from '../api/sessions';
import type { Geometry, SessionInfo, TickRecord } from '../api/types';
import { ReconnectingSocket, connLabel } from '../api/ws';
import { h, errorBox } from '../lib/dom';
import { FrameInterpolator } from '../lib/interp';
import { degFromRad, fmt } from '../lib/units';
import { SceneRenderer } from '../render/scene';
import { WheelRenderer } from '../render/wheel';
import type { Cleanup } from '../router';
import { Hud, WheelReadouts, modeLabel, wheelLegend } from './drive/hud';
import { poseOf, torqueMaxOf } from './drive/session';
import { eventLabel } from '../lib/trace';

export async function livePage(root: HTMLElement, params: Record<string, string>): Promise<Cleanup | void> {
  const id = params.id ?? '';
  let info: SessionInfo;
  let geometry: Geometry;
  try {
    [info, geometry] = await Promise.all([getSession(id), getGeometry(id)]);
  } catch (e) {
    root.append(h('h1', null, 'Live'), errorBox(`Could not open session ${id}: ${errorText(e)}`));
    return;
  }
  const torqueMax = torqueMaxOf(info.settings);
  const sceneCanvas = h('canvas', { class: 'scene' });
  const wheelCanvas = h('canvas', { class: 'wheel-canvas', style: 'cursor:default' });
  const hud = new Hud(modeLabel(info));
  const conn = h('span', { class: 'conn connecting' }, 'connecting…');
  const log = h('ol', { class: 'events muted', reversed: true });
  const noEvents = h('p', { class: 'muted' }, 'none yet');
  const read = new WheelReadouts(false);
  const status = h('span', { class: 'badge live' }, info.state);
  const msgs = h('div');
  root.append(
    h('div', { class: 'controls' }, h('strong', null, `Watching ${info.trainee} · ${info.mode} · ${info.course}`), status, conn, h('a', { href: `#/sessions/${id}` }, 'review')),
    msgs,
    h('div', { class: 'drive-grid' },
      h('div', { class: 'scene-wrap' }, sceneCanvas, hud.el, hud.banner),
      h('div', { class: 'side' }, h('div', { class: 'card' }, wheelCanvas, wheelLegend(), read.el), h('div', { class: 'card' }, h('strong', null, 'Events'), noEvents, log)),
    ),
  );
  hud.setBanner(null);
  const scene = new SceneRenderer(sceneCanvas, geometry);
  const wheel = new WheelRenderer(wheelCanvas);
  const interp = new FrameInterpolator(0.066);
  let latest: TickRecord | null = null;
  let over = false;
  const sock = new ReconnectingSocket(() => sessionSocketUrl(id, 'role=viewer'), {
    onState: (s) => {
      conn.className = `conn ${s.kind}`;
      conn.textContent = connLabel(s);
      if (s.kind === 'waiting' && (s.attempt === 1 || s.attempt % 3 === 0) && !over) {
        void sessionGone(id).then((g) => {
          if (!g?.gone || over) return;
          over = true;
          sock.close(g.why);
          status.className = 'badge';
          status.textContent = g.state ?? 'over';
          hud.setBanner('Session over', g.why);
        });
      }
    },
    messages: {
      state: (m) => {
        if (latest && m.tick.time_s < latest.time_s) scene.reset();
        latest = m.tick;
        interp.push(m.tick.time_s, poseOf(m.tick), performance.now());
        for (const e of m.tick.events) {
          if (e.kind === 'cone_hit') scene.markHit(e.cone);
          log.prepend(h('li', null, `${fmt(m.tick.time_s, 1)} s: ${eventLabel(e)}`));
          noEvents.hidden = true;
        }
        hud.update({ speed_mps: m.tick.car.speed_mps, speed_command_mps: m.tick.input.speed_command_mps, lap_time_s: m.lap_time_s, cones_hit: m.cones_hit, authority: m.tick.authority });
        status.textContent = m.session_state;
      },
      status: (m) => {
        status.textContent = m.session_state + (m.reason ? ` (${m.reason})` : '');
      },
      meta: (m) => scene.setGeometry(m.geometry),
      summary: () => {
        status.className = 'badge';
        status.textContent = 'finished';
        hud.setBanner('Finished', 'the review is ready');
        over = true;
        sock.close('session finished');
      },
      error: (m) => {
        msgs.replaceChildren(errorBox(`Server: ${m.message} (${m.code})`));
      },
    },
  });
  let raf = 0;
  const frame = () => {
    raf = requestAnimationFrame(frame);
    const p = interp.sample(performance.now());
    scene.draw(p, latest?.car.road_wheel_angle_rad ?? 0);
    const v = { wheel_angle_rad: p?.wheel_angle_rad ?? 0, hand_angle_rad: p?.hand_angle_rad ?? null, expert_angle_rad: p?.expert_angle_rad ?? null, guidance_torque_nm: p?.guidance_torque_nm ?? 0, torque_max_nm: torqueMax };
    wheel.draw(v);
    read.update(v);
    wheelCanvas.dataset.wheelDeg = degFromRad(p?.wheel_angle_rad ?? 0).toFixed(1);
  };
  raf = requestAnimationFrame(frame);
  return () => {
    cancelAnimationFrame(raf);
    sock.close('left the page');
  };
}
