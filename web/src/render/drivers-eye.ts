//! The driver's-eye view (three.js, WebGL): the road with its edge lines and
//! 10 m marks, the cone-set areas with their entry and exit gates, every
//! cone where the server puts it (hit ones knocked over, indexed like
//! `cone_hit` events), the start line, the finish line with its gantry, the
//! grass, the sky and the horizon; the bonnet and dashboard seen from the
//! driver's seat, sized from the served car; an inset rear-view mirror; and,
//! on request, the expert's path (from the server) as a ghost ribbon.
//!
//! Everything drawn comes from the served `Geometry` (and the expert path
//! from the server); nothing of the course is re-derived here. Course
//! coordinates go to three.js only through `threeFromCourse`. This module is
//! loaded on demand (a dynamic import), so three.js stays out of the pages
//! that do not draw it.

import {
  BoxGeometry,
  BufferGeometry,
  Color,
  ConeGeometry,
  DirectionalLight,
  DoubleSide,
  Float32BufferAttribute,
  Fog,
  Group,
  HemisphereLight,
  InstancedMesh,
  Matrix4,
  Mesh,
  MeshBasicMaterial,
  MeshLambertMaterial,
  PerspectiveCamera,
  Quaternion,
  Scene,
  Vector3,
  WebGLRenderer,
  type Material,
  type Object3D,
} from 'three';
import type { Geometry, PathPoint } from '../api/types';
import type { Pose } from '../lib/interp';
import { CAMERA_YAW_BACKWARD_RAD, CAMERA_YAW_FORWARD_RAD, threeFromCourse } from './frame';
import { RenderScale } from './render-scale';
import { BANNER_HEIGHT_M, COLORS, CONE_HEIGHT_M, GANTRY_HEIGHT_M, GHOST_WIDTH_M, GROUND_MARGIN_M, LINE_WIDTH_M, SKY_RADIUS_M, checkerTexture, flatRects, grassTexture, ribbon, skyDome } from './eye-parts';

// --- The driver's seat: not in the served car, which describes its body
// for collisions. Typical of a left-hand-drive saloon; drawing only.
/** Eye behind the front axle, as a share of the wheelbase (about the B-pillar). */
const EYE_BEHIND_FRONT_AXLE_OF_WHEELBASE = 0.6;
/** Eye height above the ground, m. */
const EYE_HEIGHT_M = 1.25;
/** Eye left of the centre line, as a share of the body width (left-hand drive). */
const EYE_LEFT_OF_WIDTH = 0.2;
/** The windscreen's base (the bonnet's rear edge) behind the front axle, m. */
const WINDSCREEN_BEHIND_FRONT_AXLE_M = 0.4;
/** Bonnet height at the windscreen and at the bumper, m. */
const BONNET_REAR_HEIGHT_M = 0.98;
const BONNET_FRONT_HEIGHT_M = 0.9;
/** The camera looks this far below the horizon, rad (more road, as a driver looks ahead of the car). */
const CAMERA_PITCH_DOWN_RAD = 0.01;
/** Vertical field of view of the windscreen view and of the mirror, degrees. */
const FOV_DEG = 46;
const MIRROR_FOV_DEG = 18;
/** Mirror inset: width as a share of the view's width, and its aspect (w/h). */
const MIRROR_WIDTH_OF_VIEW = 0.28;
const MIRROR_ASPECT = 3.6;

export class DriversEyeRenderer {
  /** Frames drawn so far (the e2e test's frame-rate probe reads it). */
  frames = 0;
  private readonly renderer: WebGLRenderer;
  private readonly scene = new Scene();
  private readonly course = new Group();
  private readonly car = new Group();
  private readonly camera = new PerspectiveCamera(FOV_DEG, 1, 0.1, SKY_RADIUS_M * 1.2);
  private readonly mirror = new PerspectiveCamera(MIRROR_FOV_DEG, MIRROR_ASPECT, 0.5, SKY_RADIUS_M * 1.2);
  private readonly sky = skyDome();
  private cones: InstancedMesh | null = null;
  private ghost: Mesh | null = null;
  private ghostPoints: readonly PathPoint[] | null = null;
  private readonly hit = new Set<number>();
  private size = { w: 0, h: 0 };
  private readonly dpr = Math.min(window.devicePixelRatio || 1, 2);
  private readonly resolution = new RenderScale();
  private lastFrame_ms: number | null = null;

  constructor(
    private readonly canvas: HTMLCanvasElement,
    private geometry: Geometry,
  ) {
    // No multisampling: it is dear on a software renderer, and the scene is mostly large flat shapes.
    this.renderer = new WebGLRenderer({ canvas, antialias: false, powerPreference: 'high-performance' });
    this.renderer.setPixelRatio(this.dpr);
    this.scene.background = new Color(COLORS.horizon);
    this.scene.fog = new Fog(COLORS.horizon, 150, 900);
    this.scene.add(new HemisphereLight(0xdfeeff, 0x4a5a3a, 2.2));
    const sun = new DirectionalLight(0xffffff, 1.6);
    sun.position.set(-40, 80, 30);
    this.scene.add(sun, this.course, this.car);
    this.buildCar();
    this.buildCourse();
  }

  /** The session's geometry as the server sent it again (the WebSocket's `meta` frame). */
  setGeometry(g: Geometry): void {
    this.geometry = g;
    this.clearGroup(this.course);
    this.clearGroup(this.car);
    this.buildCar();
    this.buildCourse();
    for (const i of this.hit) this.placeCone(i);
    this.setGhost(this.ghostPoints);
  }

  markHit(cone: number): void {
    if (this.hit.has(cone)) return;
    this.hit.add(cone);
    this.placeCone(cone);
  }

  reset(): void {
    const was = [...this.hit];
    this.hit.clear();
    for (const i of was) this.placeCone(i);
  }

  /** The expert's path as a ghost ribbon on the road; `null` removes it. */
  setGhost(points: readonly PathPoint[] | null): void {
    this.ghostPoints = points;
    if (this.ghost) {
      this.course.remove(this.ghost);
      this.disposeObject(this.ghost);
      this.ghost = null;
    }
    if (!points || points.length < 2) return;
    this.ghost = new Mesh(ribbon(points, GHOST_WIDTH_M, 0.03), new MeshBasicMaterial({ color: COLORS.ghost, transparent: true, opacity: 0.55, depthWrite: false, side: DoubleSide }));
    this.ghost.renderOrder = 5;
    this.course.add(this.ghost);
  }

  /** The resolution scale in force (see `RenderScale`). */
  get renderScale(): number {
    return this.resolution.scale;
  }

  /** Draws the view for `pose` (null: the car on the start line) at wall time `now_ms`. */
  draw(pose: Pose | null, now_ms = performance.now()): void {
    if (this.lastFrame_ms != null && this.resolution.frame(now_ms - this.lastFrame_ms, now_ms)) {
      this.renderer.setPixelRatio(this.dpr * this.resolution.scale);
    }
    this.lastFrame_ms = now_ms;
    const w = Math.max(1, this.canvas.clientWidth);
    const h = Math.max(1, this.canvas.clientHeight);
    if (w !== this.size.w || h !== this.size.h) {
      this.renderer.setSize(w, h, false);
      this.camera.aspect = w / h;
      this.camera.updateProjectionMatrix();
      this.size = { w, h };
    }
    const start = this.geometry.course.start;
    const at = threeFromCourse(pose?.x_m ?? start.x_m, pose?.y_m ?? start.y_m, 0, pose?.heading_rad ?? start.heading_rad ?? 0);
    this.car.position.set(at.x, at.y, at.z);
    this.car.rotation.y = at.yaw_rad;

    const r = this.renderer;
    r.setScissorTest(false);
    r.setViewport(0, 0, w, h);
    r.render(this.scene, this.camera);

    // The mirror: an inset at the top centre, with a dark frame.
    const mw = Math.round(w * MIRROR_WIDTH_OF_VIEW);
    const mh = Math.round(mw / MIRROR_ASPECT);
    const mx = Math.round((w - mw) / 2);
    const my = h - mh - Math.round(h * 0.03); // from the bottom, as WebGL counts
    const border = 3;
    r.setScissorTest(true);
    r.setScissor(mx - border, my - border, mw + 2 * border, mh + 2 * border);
    r.setViewport(mx - border, my - border, mw + 2 * border, mh + 2 * border);
    r.setClearColor(COLORS.mirrorFrame, 1);
    r.clear();
    r.setScissor(mx, my, mw, mh);
    r.setViewport(mx, my, mw, mh);
    r.render(this.scene, this.mirror);
    r.setScissorTest(false);
    this.frames++;
  }

  dispose(): void {
    this.clearGroup(this.course);
    this.clearGroup(this.car);
    this.disposeObject(this.sky);
    this.renderer.dispose();
    this.renderer.forceContextLoss();
  }

  // --- building

  private buildCar(): void {
    const g = this.geometry.car;
    const wheelbase = g.cg_to_front_axle_m + g.cg_to_rear_axle_m;
    const frontAxle = g.cg_to_front_axle_m;
    const eyeX = frontAxle - EYE_BEHIND_FRONT_AXLE_OF_WHEELBASE * wheelbase;
    const eyeY = EYE_LEFT_OF_WIDTH * g.width_m;
    const bumperX = frontAxle + g.front_overhang_m;
    const screenX = frontAxle - WINDSCREEN_BEHIND_FRONT_AXLE_M;

    const eye = threeFromCourse(eyeX, eyeY, EYE_HEIGHT_M);
    this.camera.position.set(eye.x, eye.y, eye.z);
    this.camera.rotation.set(-CAMERA_PITCH_DOWN_RAD, CAMERA_YAW_FORWARD_RAD, 0, 'YXZ');
    // The mirror hangs at the top of the windscreen, in front of the eye, looking back.
    const m = threeFromCourse(eyeX + 0.5, 0, EYE_HEIGHT_M + 0.15);
    this.mirror.position.set(m.x, m.y, m.z);
    this.mirror.rotation.set(0, CAMERA_YAW_BACKWARD_RAD, 0, 'YXZ');
    this.mirror.updateProjectionMatrix();
    // A mirror shows left and right swapped: flip the projection's x (materials are double-sided).
    this.mirror.projectionMatrix.elements[0] = -(this.mirror.projectionMatrix.elements[0] ?? 1);
    this.mirror.projectionMatrixInverse.copy(this.mirror.projectionMatrix).invert();

    // Bonnet: a crowned surface from the windscreen to the bumper, the body's width.
    const half = g.width_m / 2;
    const cols = 8;
    const pos: number[] = [];
    const point = (u: number, v: number) => {
      // u across (0 = right edge, 1 = left), v along (0 = windscreen, 1 = bumper).
      const y = -half + u * 2 * half * (1 - 0.06 * v);
      const x = screenX + v * (bumperX - screenX);
      const crown = 0.05 * Math.sin(Math.PI * u) * Math.sin(Math.PI * 0.8 * v); // none at the windscreen, where the dashboard meets it
      const z = BONNET_REAR_HEIGHT_M + (BONNET_FRONT_HEIGHT_M - BONNET_REAR_HEIGHT_M) * Math.pow(v, 1.6) + crown;
      return threeFromCourse(x, y, z);
    };
    for (let i = 0; i < cols; i++) {
      const u0 = i / cols, u1 = (i + 1) / cols;
      const a = point(u0, 0), b = point(u1, 0), c = point(u1, 1), d = point(u0, 1);
      for (const p of [a, c, b, a, d, c]) pos.push(p.x, p.y, p.z); // counter-clockwise from above
    }
    const bonnet = new BufferGeometry();
    bonnet.setAttribute('position', new Float32BufferAttribute(pos, 3));
    bonnet.computeVertexNormals();
    this.car.add(new Mesh(bonnet, new MeshLambertMaterial({ color: COLORS.body, side: DoubleSide })));

    // Dashboard: a dark block under the windscreen, from the bonnet's rear edge towards the driver.
    const dashDepth = Math.max(0.2, screenX - (eyeX + 0.45));
    const dashHeight = 0.3;
    const dash = new Mesh(new BoxGeometry(dashDepth, dashHeight, g.width_m), new MeshLambertMaterial({ color: COLORS.dash, side: DoubleSide }));
    // Its top a little over the bonnet's rear edge, so no gap shows between them.
    const dc = threeFromCourse(screenX - dashDepth / 2, 0, BONNET_REAR_HEIGHT_M + 0.005 - dashHeight / 2);
    dash.position.set(dc.x, dc.y, dc.z);
    this.car.add(dash, this.camera, this.mirror, this.sky);
    const s = threeFromCourse(eyeX, eyeY, 0);
    this.sky.position.set(s.x, s.y, s.z);
  }

  private buildCourse(): void {
    const { course, cones } = this.geometry;
    const road = course.road;
    const basic = (color: number, extra: Partial<{ transparent: boolean; opacity: number }> = {}) =>
      new MeshBasicMaterial({ color, side: DoubleSide, depthWrite: false, ...extra });
    // Flat layers do not write depth and are drawn in order (grass, road, paint), so
    // nothing lying on the ground flickers; cones and the car, drawn after them, do.
    const flat = (geom: BufferGeometry, material: Material, order: number) => {
      const m = new Mesh(geom, material);
      m.renderOrder = order;
      this.course.add(m);
      return m;
    };

    const grass = grassTexture();
    const gx0 = road.x_start_m - GROUND_MARGIN_M, gx1 = road.x_end_m + GROUND_MARGIN_M;
    const gy0 = road.y_min_m - GROUND_MARGIN_M, gy1 = road.y_max_m + GROUND_MARGIN_M;
    flat(flatRects([[gx0, gx1, gy0, gy1]], 0, { u_m: 4, v_m: 4 }), new MeshBasicMaterial({ map: grass, side: DoubleSide, depthWrite: false }), 0);
    flat(flatRects([[road.x_start_m, road.x_end_m, road.y_min_m, road.y_max_m]], 0), basic(COLORS.road), 1);

    const sets = course.cone_sets.map((s) => [s.x_start_m, s.x_end_m, s.y_min_m, s.y_max_m] as const);
    if (sets.length) flat(flatRects(sets, 0), basic(COLORS.setArea, { transparent: true, opacity: 0.22 }), 2);

    // Paint: road edges, 10 m marks at the edges, the start line, and each set's entry and exit gates.
    const lw = LINE_WIDTH_M;
    const paint: Array<readonly [number, number, number, number]> = [
      [road.x_start_m, road.x_end_m, road.y_min_m + 0.15, road.y_min_m + 0.15 + lw],
      [road.x_start_m, road.x_end_m, road.y_max_m - 0.15 - lw, road.y_max_m - 0.15],
      [course.start.x_m - lw / 2, course.start.x_m + lw / 2, road.y_min_m, road.y_max_m],
    ];
    for (let x = Math.ceil(road.x_start_m / 10) * 10; x <= road.x_end_m; x += 10) {
      paint.push([x - 0.1, x + 0.1, road.y_min_m + 0.15, road.y_min_m + 0.9], [x - 0.1, x + 0.1, road.y_max_m - 0.9, road.y_max_m - 0.15]);
    }
    flat(flatRects(paint, 0), basic(COLORS.paint), 3);
    const gates = course.cone_sets.flatMap((s) => [[s.x_start_m - lw / 2, s.x_start_m + lw / 2, s.y_min_m, s.y_max_m], [s.x_end_m - lw / 2, s.x_end_m + lw / 2, s.y_min_m, s.y_max_m]] as const);
    if (gates.length) flat(flatRects(gates, 0), basic(COLORS.setArea), 3);

    // Finish: a checkered band across the road and a gantry over it.
    const checker = checkerTexture();
    const f = course.finish_x_m;
    const roadW = road.y_max_m - road.y_min_m;
    flat(flatRects([[f - 1, f, road.y_min_m, road.y_max_m]], 0, { u_m: 1, v_m: 1 }), new MeshBasicMaterial({ map: checker, side: DoubleSide, depthWrite: false }), 3);
    const postMat = new MeshLambertMaterial({ color: COLORS.post });
    for (const y of [road.y_min_m - 0.3, road.y_max_m + 0.3]) {
      const post = new Mesh(new BoxGeometry(0.2, GANTRY_HEIGHT_M, 0.2), postMat);
      const p = threeFromCourse(f, y, GANTRY_HEIGHT_M / 2);
      post.position.set(p.x, p.y, p.z);
      this.course.add(post);
    }
    const bannerTex = checker.clone();
    bannerTex.repeat.set((roadW + 0.6) / 0.7, 1);
    bannerTex.needsUpdate = true;
    const banner = new Mesh(new BoxGeometry(0.08, BANNER_HEIGHT_M, roadW + 0.6), new MeshBasicMaterial({ map: bannerTex }));
    const b = threeFromCourse(f, (road.y_min_m + road.y_max_m) / 2, GANTRY_HEIGHT_M - BANNER_HEIGHT_M / 2);
    banner.position.set(b.x, b.y, b.z);
    this.course.add(banner);

    // Cones: one instanced mesh, in the served order (so hit events index it).
    const radius = course.cone_radius_m ?? 0.15;
    const coneGeom = new ConeGeometry(radius, CONE_HEIGHT_M, 16);
    coneGeom.translate(0, CONE_HEIGHT_M / 2, 0);
    this.cones = new InstancedMesh(coneGeom, new MeshLambertMaterial({ color: 0xffffff }), Math.max(1, cones.length));
    this.cones.count = cones.length;
    for (let i = 0; i < cones.length; i++) this.placeCone(i);
    this.course.add(this.cones);
  }

  private placeCone(i: number): void {
    const cone = this.geometry.cones[i];
    if (!this.cones || !cone) return;
    const p = threeFromCourse(cone.x_m, cone.y_m, 0);
    const hit = this.hit.has(i);
    // A hit cone lies knocked over, forwards along the course.
    const q = new Quaternion();
    if (hit) q.setFromAxisAngle(new Vector3(0, 0, 1), -1.35);
    this.cones.setMatrixAt(i, new Matrix4().compose(new Vector3(p.x, p.y + (hit ? 0.12 : 0), p.z), q, new Vector3(1, 1, 1)));
    this.cones.setColorAt(i, new Color(hit ? COLORS.coneHit : COLORS.cone));
    this.cones.instanceMatrix.needsUpdate = true;
    if (this.cones.instanceColor) this.cones.instanceColor.needsUpdate = true;
  }

  private clearGroup(g: Group): void {
    for (const child of [...g.children]) {
      g.remove(child);
      if (child !== this.camera && child !== this.mirror && child !== this.sky) this.disposeObject(child);
    }
    if (g === this.course) {
      this.cones = null;
      this.ghost = null;
    }
  }

  private disposeObject(o: Object3D): void {
    o.traverse((n) => {
      if (n instanceof Mesh) {
        n.geometry.dispose();
        const mats: Material[] = Array.isArray(n.material) ? n.material : [n.material];
        for (const m of mats) {
          if (m instanceof MeshBasicMaterial) m.map?.dispose();
          m.dispose();
        }
      }
    });
  }
}
