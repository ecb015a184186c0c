//! The course as the drive page and the review's replay show it: the
//! top-down map (`SceneRenderer`, 2D canvas) or the driver's-eye view
//! (`DriversEyeRenderer`, WebGL, with mirror and speedometer), switched by a
//! button or the V key and remembered in localStorage. three.js is loaded
//! the first time the driver's-eye view is shown, so pages that never show
//! it never download it. Both views draw the same pose and the same served
//! geometry; hits and the ghost path are kept here so a view switched to
//! later shows them too.

import type { Geometry, PathPoint } from '../api/types';
import { h } from '../lib/dom';
import type { Pose } from '../lib/interp';
import { loadView, otherView, saveView, viewLabel, type ViewKind } from '../lib/prefs';
import type { DriversEyeRenderer } from '../render/drivers-eye';
import { SceneRenderer } from '../render/scene';
import { Speedometer } from '../render/speedometer';

export class CourseView {
  /** The top-down canvas (also where pages put their test data attributes). */
  readonly sceneCanvas: HTMLCanvasElement;
  readonly scene: SceneRenderer;
  /** A button that switches the view (for the page's controls). */
  readonly toggleButton: HTMLButtonElement;
  private readonly eyeCanvas = h('canvas', { class: 'drivers-eye', hidden: true, 'aria-label': "driver's-eye view with the rear-view mirror" });
  private readonly dial = new Speedometer();
  private eye: DriversEyeRenderer | null = null;
  private loading: Promise<void> | null = null;
  private wanted: ViewKind;
  private shown: ViewKind = 'top';
  private readonly hits = new Set<number>();
  private ghost: readonly PathPoint[] | null = null;
  private disposed = false;

  constructor(
    private readonly wrap: HTMLElement,
    private geometry: Geometry,
    /** Keep the choice in localStorage (and start from it). */
    private readonly remember = true,
  ) {
    this.sceneCanvas = h('canvas', { class: 'scene', 'aria-label': 'top-down view of the course and the car' });
    this.scene = new SceneRenderer(this.sceneCanvas, geometry);
    this.dial.el.classList.add('hidden-dial');
    this.toggleButton = h('button', { type: 'button', class: 'view-toggle', title: 'switch the view (V)', onclick: () => this.toggle() });
    wrap.prepend(this.sceneCanvas, this.eyeCanvas);
    wrap.append(this.dial.el);
    this.wanted = remember ? loadView() : 'top';
    this.apply();
  }

  get view(): ViewKind {
    return this.shown;
  }

  toggle(): void {
    this.setView(otherView(this.wanted));
  }

  setView(v: ViewKind): void {
    this.wanted = v;
    if (this.remember) saveView(v);
    this.apply();
  }

  setGeometry(g: Geometry): void {
    this.geometry = g;
    this.scene.setGeometry(g);
    this.eye?.setGeometry(g);
  }

  markHit(cone: number): void {
    this.hits.add(cone);
    this.scene.markHit(cone);
    this.eye?.markHit(cone);
  }

  reset(): void {
    this.hits.clear();
    this.scene.reset();
    this.eye?.reset();
  }

  /** The expert's path as a ghost on the road (both views); `null` for none. */
  setGhost(points: readonly PathPoint[] | null): void {
    this.ghost = points;
    this.scene.setGhost(points);
    this.eye?.setGhost(points);
  }

  draw(pose: Pose | null, road_wheel_angle_rad = 0): void {
    if (this.shown === 'eye' && this.eye) {
      this.eye.draw(pose);
      this.eyeCanvas.dataset.frames = String(this.eye.frames);
      this.eyeCanvas.dataset.renderScale = String(this.eye.renderScale);
      this.dial.set(pose?.speed_mps ?? 0);
    } else {
      this.scene.draw(pose, road_wheel_angle_rad);
    }
  }

  dispose(): void {
    this.disposed = true;
    this.eye?.dispose();
    this.eye = null;
  }

  private apply(): void {
    if (this.wanted === 'eye' && !this.eye) this.loading ??= this.loadEye();
    const shown: ViewKind = this.wanted === 'eye' && this.eye ? 'eye' : 'top';
    this.shown = shown;
    this.sceneCanvas.hidden = shown !== 'top';
    this.eyeCanvas.hidden = shown !== 'eye';
    this.dial.el.classList.toggle('hidden-dial', shown !== 'eye');
    this.wrap.dataset.view = shown;
    this.wrap.dataset.viewWanted = this.wanted;
    this.toggleButton.textContent = `view: ${viewLabel(this.wanted)} (V)`;
    this.toggleButton.setAttribute('aria-pressed', String(this.wanted === 'eye'));
  }

  private async loadEye(): Promise<void> {
    try {
      const { DriversEyeRenderer } = await import('../render/drivers-eye');
      if (this.disposed) return;
      const eye = new DriversEyeRenderer(this.eyeCanvas, this.geometry);
      for (const i of this.hits) eye.markHit(i);
      eye.setGhost(this.ghost);
      this.eye = eye;
      delete this.wrap.dataset.viewError;
    } catch (e) {
      // No WebGL (or the chunk failed to load): stay on the map and say why.
      this.wanted = 'top';
      this.wrap.dataset.viewError = e instanceof Error ? e.message : String(e);
      this.toggleButton.title = `The driver's-eye view cannot be shown here: ${this.wrap.dataset.viewError}`;
    } finally {
      this.loading = null;
      if (!this.disposed) this.apply();
    }
  }
}
