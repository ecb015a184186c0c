//! The drive page's sound: the mute button (and M), remembered in prefs;
//! the audio graph made on the driver's first gesture on the page (a click
//! or a key: browsers keep audio from starting without one); each state
//! frame turned into the graph's targets and cues (`lib/sound.ts`). Sound
//! only while the session runs, the socket is open, the tab is shown and
//! the driver has not muted it; anything else fades it out, and leaving
//! the page closes the graph.
//!
//! The button carries what the graph was last set to, for tests and
//! tooling — the very values handed to WebAudio: `data-engine-hz`,
//! `data-rpm`, `data-gear`, `data-cutoff-hz`, `data-engine-gain`,
//! `data-tyre-level`, `data-tyre-gain`, `data-master-gain`, `data-muted`,
//! `data-audio` (the context's state, `off` before the first gesture), the
//! counts of cues played (`data-cone-sounds`, `data-gate-sounds`) and the
//! level leaving the graph (`data-level`, RMS).

import type { TickRecord } from '../../api/types';
import { h } from '../../lib/dom';
import { loadMuted, saveMuted } from '../../lib/prefs';
import {
  CUES, cuesOf, engineAtRest, engineStep, isAudible, soundTargets, tyreLevel,
  type CueKind, type EngineFrame, type EngineState, type SoundTargets,
} from '../../lib/sound';
import { AudioOut } from '../../render/audio';

/** The output level on the button is read this often, ms (also when no frames come: paused, over). */
const LEVEL_READ_MS = 200;

export class CockpitSound {
  readonly button: HTMLButtonElement;
  private muted = loadMuted();
  private running = false;
  private connected = false;
  private visible = document.visibilityState !== 'hidden';
  private audio: AudioOut | null = null;
  /** No WebAudio here (or it failed to start): stay silent, and say so in the button's title. */
  private unavailable = false;
  private engine: EngineFrame = engineAtRest();
  private engineState: EngineState | null = null;
  private tyre = 0;
  private lastTick: number | null = null;
  /** The running count of cone hits at the last frame (null: no frame yet, so a reload does not replay old hits). */
  private lastConesHit: number | null = null;
  private readonly played: Record<CueKind, number> = { cone: 0, gate: 0 };
  private levelTimer: ReturnType<typeof setInterval> | null = null;
  private readonly unlockOnGesture = () => this.unlock();
  private readonly onVisibility = () => {
    this.visible = document.visibilityState !== 'hidden';
    this.refresh();
  };
  private readonly onPageHide = () => {
    this.visible = false;
    this.refresh();
  };

  /** `rear_share`: l_r / L of the served car (`rearShareOf`). */
  constructor(private readonly rear_share: number) {
    this.button = h('button', { type: 'button', class: 'sound-toggle', title: 'mute the engine, tyre and cue sounds (M)', onclick: () => this.toggle() }, 'mute (M)');
    // Capture: the gesture unlocks audio before the page acts on it (Start, Space, M).
    window.addEventListener('pointerdown', this.unlockOnGesture, true);
    window.addEventListener('keydown', this.unlockOnGesture, true);
    document.addEventListener('visibilitychange', this.onVisibility);
    window.addEventListener('pagehide', this.onPageHide);
    this.refresh();
  }

  toggle(): void {
    this.muted = !this.muted;
    saveMuted(this.muted);
    this.unlock(); // a click or M is a gesture: the first unmute may start the graph
    this.refresh();
  }

  /** Makes (or resumes) the graph; called from user gestures only. Muted, nothing is made. */
  unlock(): void {
    if (this.muted || this.unavailable) return;
    if (this.audio) {
      this.audio.resume();
      return;
    }
    this.audio = AudioOut.create(this.targets());
    if (!this.audio) this.unavailable = true;
    else this.levelTimer = setInterval(() => this.readLevel(), LEVEL_READ_MS);
    this.refresh();
  }

  /** Running and not over: sound may play. */
  setRunning(on: boolean): void {
    this.running = on;
    this.refresh();
  }

  setConnected(on: boolean): void {
    this.connected = on;
    this.refresh();
  }

  /** The run was reset (time went back): start the engine afresh, no cue for the counts going down. */
  reset(): void {
    this.engineState = null;
    this.lastTick = null;
    this.lastConesHit = null;
  }

  /** One state frame: the engine, the tyres and the cues of its events (each tick's once). */
  onFrame(t: TickRecord, cones_hit: number): void {
    if (this.lastTick != null && t.tick < this.lastTick) this.reset();
    const fresh = t.tick !== this.lastTick;
    this.lastTick = t.tick;
    this.engine = engineStep(this.engineState, t.car.speed_mps, t.time_s, t.input);
    this.engineState = this.engine.state;
    this.tyre = tyreLevel(t.car, this.rear_share);
    const cues = fresh ? cuesOf(t.events, cones_hit, this.lastConesHit ?? cones_hit) : { cone: 0, gate: 0 };
    this.lastConesHit = cones_hit;
    if (this.audio && this.audible()) {
      for (const kind of ['cone', 'gate'] as const) {
        for (let i = 0; i < cues[kind]; i++) {
          this.audio.play(CUES[kind]);
          this.played[kind]++;
        }
      }
    }
    this.refresh();
  }

  dispose(): void {
    window.removeEventListener('pointerdown', this.unlockOnGesture, true);
    window.removeEventListener('keydown', this.unlockOnGesture, true);
    document.removeEventListener('visibilitychange', this.onVisibility);
    window.removeEventListener('pagehide', this.onPageHide);
    if (this.levelTimer != null) clearInterval(this.levelTimer);
    this.audio?.close();
    this.audio = null;
  }

  private audible(): boolean {
    return this.audio != null && isAudible({ muted: this.muted, running: this.running, connected: this.connected, visible: this.visible });
  }

  private targets(): SoundTargets {
    return soundTargets(this.engine, this.tyre, this.audible());
  }

  /** Sets the graph and the button from the current state. */
  private refresh(): void {
    const t = this.targets();
    this.audio?.apply(t);
    const b = this.button;
    b.setAttribute('aria-pressed', String(this.muted));
    const d = b.dataset;
    d.muted = String(this.muted);
    d.engineHz = t.engine_hz.toFixed(2);
    d.rpm = t.rpm.toFixed(0);
    d.gear = String(t.gear);
    d.cutoffHz = t.cutoff_hz.toFixed(0);
    d.engineGain = t.engine_gain.toFixed(4);
    d.tyreLevel = t.tyre_level.toFixed(3);
    d.tyreGain = t.tyre_gain.toFixed(4);
    d.masterGain = String(t.master_gain);
    d.coneSounds = String(this.played.cone);
    d.gateSounds = String(this.played.gate);
    this.readLevel();
    if (this.unavailable) b.title = 'this browser plays no sound (no WebAudio)';
  }

  private readLevel(): void {
    this.button.dataset.level = (this.audio?.level() ?? 0).toFixed(4);
    this.button.dataset.audio = this.audio?.state ?? (this.unavailable ? 'unavailable' : 'off');
  }
}
