//! The review's replay: play, pause and scrub a finished session at 1×, 2×
//! or 4×, in the top-down or the driver's-eye view (V switches, as on the
//! drive page), with the expert's ghost when the server gave its path; a
//! cursor follows on every chart (at the time on the time charts, at the
//! car's x on the path and heading charts, where a dot is the car).
//! Everything shown is the recording's: poses from its ticks, hits from its
//! events.

import type { Geometry, PathPoint, TickRecord } from '../api/types';
import { h } from '../lib/dom';
import { VIEW_TOGGLE_KEY } from '../lib/prefs';
import { REPLAY_RATES, ReplayClock, hitsBy, poseAt, tickIndexAt } from '../lib/replay';
import type { TimedEvent } from '../lib/trace';
import { formatLapTime } from '../lib/units';
import { PlotCursor } from '../plots/cursor';
import type { Chart } from '../plots/plots';
import { CourseView } from './course-view';

export interface ReplayInput {
  ticks: readonly TickRecord[];
  /** Session time of each tick (`sessionTimes`). */
  times: readonly number[];
  events: readonly TimedEvent[];
  runs: ReadonlyArray<[number, number]>;
  geometry: Geometry | null;
  charts: readonly Chart[];
  /** The path chart, whose cursor carries the car. */
  pathChart: Chart | null;
}

/** Trail behind the car in the top-down view: every this many ticks, at most this many points. */
const TRAIL_EVERY_TICKS = 3;
const TRAIL_POINTS = 600;

export class Replay {
  readonly el: HTMLElement;
  private readonly clock: ReplayClock;
  private readonly view: CourseView | null;
  private readonly cursors: Array<{ chart: Chart; cursor: PlotCursor }>;
  private readonly range: HTMLInputElement;
  private readonly playBtn: HTMLButtonElement;
  private readonly timeText = h('span', { class: 'replay-time' });
  private readonly ghostBox = h('input', { type: 'checkbox', name: 'ghost' });
  private ghost: readonly PathPoint[] | null = null;
  private raf = 0;
  private lastWall: number | null = null;
  private dirty = true;
  private lastTick = -1;
  private hitKey = '';
  private readonly onKey = (e: KeyboardEvent) => {
    const t = e.target;
    if (t instanceof HTMLInputElement && t.type !== 'range' && t.type !== 'checkbox') return;
    if (e.code === VIEW_TOGGLE_KEY && !e.repeat && this.view) {
      this.view.toggle();
      this.dirty = true;
    }
  };

  constructor(private readonly inp: ReplayInput) {
    const start = inp.times[0] ?? 0;
    const end = inp.times[inp.times.length - 1] ?? 0;
    this.clock = new ReplayClock(start, end);
    this.range = h('input', { type: 'range', name: 'replay_t', min: String(start), max: String(end), step: String(1 / 30), value: String(start), 'aria-label': 'replay time' });
    this.range.addEventListener('input', () => {
      this.clock.seek(Number(this.range.value));
      this.dirty = true;
    });
    this.playBtn = h('button', { type: 'button', class: 'primary', 'data-replay': 'play', onclick: () => this.togglePlay() }, 'Play');
    const rate = h('select', { name: 'replay_rate', 'aria-label': 'replay speed' }, ...REPLAY_RATES.map((r) => h('option', { value: String(r) }, `${r}×`)));
    rate.addEventListener('change', () => (this.clock.rate = Number(rate.value)));
    const wrap = h('div', { class: 'scene-wrap' });
    this.view = inp.geometry ? new CourseView(wrap, inp.geometry) : null;
    this.ghostBox.addEventListener('change', () => {
      this.view?.setGhost(this.ghostBox.checked ? this.ghost : null);
      this.dirty = true;
    });
    this.el = h('div', { class: 'card replay' },
      h('h3', null, 'Replay'),
      h('div', { class: 'replay-bar' },
        this.playBtn, rate, this.range, this.timeText,
        this.view?.toggleButton,
        h('label', { class: 'ghost-label', style: 'flex-direction:row;align-items:center', hidden: true, title: "the path the expert d1 drives on this course at this session's speed" }, this.ghostBox, ' expert ghost'),
      ),
      this.view ? wrap : h('p', { class: 'muted' }, 'No course geometry: the replay shows on the charts only.'),
    );
    this.cursors = inp.charts.map((chart) => ({ chart, cursor: new PlotCursor(chart, chart === inp.pathChart) }));
    window.addEventListener('keydown', this.onKey);
    this.raf = requestAnimationFrame(this.frame);
  }

  /** The expert's path arrived: offer it as the ghost (on by default). */
  setExpertPath(points: readonly PathPoint[]): void {
    this.ghost = points;
    this.ghostBox.checked = true;
    const label = this.el.querySelector<HTMLElement>('.ghost-label');
    if (label) label.hidden = false;
    this.view?.setGhost(points);
    this.dirty = true;
  }

  dispose(): void {
    cancelAnimationFrame(this.raf);
    window.removeEventListener('keydown', this.onKey);
    this.view?.dispose();
  }

  private togglePlay(): void {
    if (this.clock.playing) this.clock.pause();
    else this.clock.play();
    this.dirty = true;
  }

  private readonly frame = (now: number) => {
    this.raf = requestAnimationFrame(this.frame);
    const dt = this.lastWall == null ? 0 : Math.min(0.1, (now - this.lastWall) / 1000);
    this.lastWall = now;
    const moved = this.clock.advance(dt);
    // Idle: still redraw now and then (the driver's-eye view may have just loaded, the page resized).
    if (!moved && !this.dirty && Math.floor(now / 400) === Math.floor((now - dt * 1000) / 400)) return;
    this.dirty = false;
    this.show();
  };

  private show(): void {
    const { ticks, times, events, runs } = this.inp;
    const t = this.clock.t_s;
    this.range.value = String(t);
    this.playBtn.textContent = this.clock.playing ? 'Pause' : 'Play';
    this.playBtn.dataset.replay = this.clock.playing ? 'pause' : 'play';
    this.timeText.textContent = `${formatLapTime(t - this.clock.start_s)} / ${formatLapTime(this.clock.end_s - this.clock.start_s)}`;
    this.el.dataset.t = t.toFixed(2);
    this.el.dataset.playing = String(this.clock.playing);
    const pose = poseAt(ticks, times, t);
    const i = tickIndexAt(times, t);
    const run = runs.find(([a, b]) => i >= a && i < b) ?? [0, ticks.length];
    if (this.view && i !== this.lastTick) {
      this.lastTick = i;
      const hits = hitsBy(events, times[run[0]] ?? 0, t);
      const key = [...hits].sort((a, b) => a - b).join(',');
      if (key !== this.hitKey) {
        this.hitKey = key;
        this.view.reset();
        for (const c of hits) this.view.markHit(c);
      }
      const trail: Array<[number, number]> = [];
      for (let k = Math.max(run[0], i - TRAIL_POINTS * TRAIL_EVERY_TICKS); k <= i; k += TRAIL_EVERY_TICKS) {
        const tk = ticks[k];
        if (tk) trail.push([tk.car.x_m, tk.car.y_m]);
      }
      this.view.scene.setTrail(trail);
    }
    this.view?.draw(pose, ticks[i]?.car.road_wheel_angle_rad ?? 0);
    if (pose) {
      this.el.dataset.carX = pose.x_m.toFixed(2);
      for (const { chart, cursor } of this.cursors) cursor.set(chart.axis === 'time' ? t : pose.x_m, pose.y_m);
    }
  }
}
