//! The numbers over the scene: speed, lap time, cone hits, mode, authority,
//! the session state banner, and a warning while the car is outside the
//! speeds the expert was trained on (the server says when: `untrained_speed`).

import type { Mode, SessionSettings } from '../../api/types';
import { h } from '../../lib/dom';
import { degFromRad, fmt, formatLapTime, kmhFromMps } from '../../lib/units';
import { WHEEL_COLORS } from '../../render/wheel';

export class Hud {
  readonly el: HTMLElement;
  readonly banner: HTMLElement;
  private readonly speed = h('div', { class: 'v big', 'data-k': 'speed' }, '0');
  private readonly target = h('div', { class: 'k', 'data-k': 'target' });
  private readonly lap = h('div', { class: 'v', 'data-k': 'lap' }, '0:00.0');
  private readonly cones = h('div', { class: 'v', 'data-k': 'cones' }, '0');
  private readonly mode = h('div', { class: 'v', 'data-k': 'mode' }, '–');
  private readonly authority = h('div', { class: 'v', 'data-k': 'authority' }, '–');
  private readonly authorityBar = h('div', { style: 'width:0%' });
  private readonly bannerText = h('span');
  private readonly bannerSub = h('small');
  /** Shown while the server says the speed is outside the expert's trained speeds. */
  readonly untrained = h('div', { class: 'untrained-speed', 'data-k': 'untrained-speed', role: 'status', hidden: true });

  constructor(mode: string) {
    const cell = (k: string, v: HTMLElement, extra?: HTMLElement) => h('div', null, h('div', { class: 'k' }, k), v, extra);
    this.mode.textContent = mode;
    this.el = h('div', { class: 'hud', 'aria-live': 'off' },
      cell('km/h', this.speed, this.target),
      cell('lap', this.lap),
      cell('cones hit', this.cones),
      cell('mode', this.mode),
      cell('authority', this.authority, h('div', { class: 'authority' }, this.authorityBar)),
      this.untrained,
    );
    this.banner = h('div', { class: 'state-banner' }, this.bannerText, this.bannerSub);
  }

  update(v: { speed_mps: number; speed_command_mps?: number | null; lap_time_s: number; cones_hit: number; authority: number }): void {
    this.speed.textContent = fmt(kmhFromMps(v.speed_mps), 0);
    this.target.textContent = v.speed_command_mps == null ? '' : `cruise ${fmt(kmhFromMps(v.speed_command_mps), 0)}`;
    this.lap.textContent = formatLapTime(v.lap_time_s);
    this.cones.textContent = String(v.cones_hit);
    this.cones.style.color = v.cones_hit > 0 ? 'var(--red)' : '';
    this.authority.textContent = fmt(v.authority, 2);
    this.authorityBar.style.width = `${Math.round(Math.max(0, Math.min(1, v.authority)) * 100)}%`;
  }

  /** The trained speeds while outside them (`null`: inside, or an expert without a range). */
  setUntrained(range: { min_mps: number; max_mps: number } | null | undefined): void {
    const text = range ? `expert trained on ${fmt(kmhFromMps(range.min_mps), 0)}–${fmt(kmhFromMps(range.max_mps), 0)} km/h: guidance is not validated at this speed` : '';
    if (this.untrained.textContent !== text) this.untrained.textContent = text;
    this.untrained.hidden = !range;
  }

  setBanner(text: string | null, sub = ''): void {
    this.banner.hidden = text == null;
    this.bannerText.textContent = text ?? '';
    this.bannerSub.textContent = sub;
  }
}

/** The numbers beside the wheel widget (a wheel drawing cannot show whole turns). */
export class WheelReadouts {
  readonly el: HTMLElement;
  private readonly wheel = h('dd', { 'data-k': 'wheel' }, '0');
  private readonly hand = h('dd', { 'data-k': 'hand' }, '–');
  private readonly expert = h('dd', { 'data-k': 'expert' }, '–');
  private readonly torque = h('dd', { 'data-k': 'torque' }, '0');
  readonly throttle = h('dd', { 'data-k': 'throttle' }, '0');
  readonly brake = h('dd', { 'data-k': 'brake' }, '0');

  constructor(pedals: boolean) {
    this.el = h('dl', { class: 'readouts' },
      h('dt', null, 'wheel angle, °'), this.wheel,
      h('dt', null, 'hand angle, °'), this.hand,
      h('dt', null, 'expert angle, °'), this.expert,
      h('dt', null, 'guidance torque, N·m'), this.torque,
      pedals ? [h('dt', null, 'throttle'), this.throttle, h('dt', null, 'brake'), this.brake] : null,
    );
  }

  update(v: { wheel_angle_rad: number; hand_angle_rad: number | null; expert_angle_rad: number | null; guidance_torque_nm: number }): void {
    this.wheel.textContent = fmt(degFromRad(v.wheel_angle_rad), 1);
    this.hand.textContent = v.hand_angle_rad == null ? 'off' : fmt(degFromRad(v.hand_angle_rad), 1);
    this.expert.textContent = v.expert_angle_rad == null ? '–' : fmt(degFromRad(v.expert_angle_rad), 1);
    this.torque.textContent = fmt(v.guidance_torque_nm, 2);
  }
}

/** The wheel widget's legend: each colour it draws with, both directions of the pull included. */
export function wheelLegendEntries(): Array<{ label: string; color: string }> {
  return [
    { label: 'wheel', color: WHEEL_COLORS.wheel },
    { label: 'hand', color: WHEEL_COLORS.hand },
    { label: 'expert', color: WHEEL_COLORS.expert },
    { label: 'pull left', color: WHEEL_COLORS.pullLeft },
    { label: 'pull right', color: WHEEL_COLORS.pullRight },
  ];
}

/** The wheel widget's colour legend. */
export function wheelLegend(): HTMLElement {
  return h('p', { class: 'legend muted' },
    ...wheelLegendEntries().map((e) => h('span', { class: 'legend-item', 'data-color': e.color }, h('i', { style: `background:${e.color}` }), e.label, ' ')));
}

/** "trainee · fading": the session mode and, when there is guidance, its kind. */
export function modeLabel(info: { mode: Mode; settings: SessionSettings }): string {
  const kind = info.settings.guidance.mode?.kind;
  return kind && info.mode !== 'demo' ? `${info.mode} · ${kind}` : info.mode;
}
