//! The top-down view that follows the car: road, cone-set areas, cones
//! (hit ones marked), start and finish lines, the expert's path when one is
//! given (from the server), the car's recent path and the car itself with
//! its front wheels turned. Course x (forward) points up the
//! screen and y (left) to the left, so the picture matches the driver's
//! view of left and right. Everything drawn comes from the session's served
//! `Geometry`: the cones where the server puts them (indexed like `cone_hit`
//! events) and the car's own dimensions.

import type { Geometry, PathPoint } from '../api/types';
import type { Pose } from '../lib/interp';
import { ctx2d, fitCanvas } from './canvas';

const TRAIL_POINTS = 600;

export class SceneRenderer {
  private readonly ctx: CanvasRenderingContext2D;
  private readonly hit = new Set<number>();
  private trail: Array<[number, number]> = [];
  private ghost: readonly PathPoint[] | null = null;

  constructor(
    private readonly canvas: HTMLCanvasElement,
    private geometry: Geometry,
  ) {
    this.ctx = ctx2d(canvas);
  }

  /** The session's geometry as the server sent it again (the WebSocket's `meta` frame). */
  setGeometry(g: Geometry): void {
    this.geometry = g;
  }

  markHit(cone: number): void {
    this.hit.add(cone);
  }

  reset(): void {
    this.hit.clear();
    this.trail = [];
  }

  /** The expert's path, drawn as a dashed green line; `null` for none. */
  setGhost(points: readonly PathPoint[] | null): void {
    this.ghost = points;
  }

  /** The path drawn behind the car, as course (x, y) points (a replay sets it for the scrubbed time). */
  setTrail(points: ReadonlyArray<readonly [number, number]>): void {
    this.trail = points.slice(-TRAIL_POINTS).map(([x, y]) => [x, y]);
  }

  get hitCount(): number {
    return this.hit.size;
  }

  draw(pose: Pose | null, road_wheel_angle_rad = 0): void {
    const { w, h, dpr } = fitCanvas(this.canvas);
    const c = this.ctx;
    c.setTransform(dpr, 0, 0, dpr, 0, 0);
    const { course, cones } = this.geometry;
    const p: Pose = pose ?? {
      x_m: course.start.x_m,
      y_m: course.start.y_m,
      heading_rad: course.start.heading_rad ?? 0,
      wheel_angle_rad: 0,
      hand_angle_rad: null,
      expert_angle_rad: null,
      guidance_torque_nm: 0,
      speed_mps: 0,
    };
    if (pose) {
      const last = this.trail[this.trail.length - 1];
      if (!last || Math.hypot(last[0] - p.x_m, last[1] - p.y_m) > 0.5) {
        this.trail.push([p.x_m, p.y_m]);
        if (this.trail.length > TRAIL_POINTS) this.trail.shift();
      }
    }

    // Camera: see further ahead at speed; the car sits low on the screen.
    const ahead_m = Math.max(35, Math.min(90, p.speed_mps * 4));
    const scale = (h * 0.72) / ahead_m; // px per metre
    const camX = p.x_m;
    const camY = (course.road.y_min_m + course.road.y_max_m) / 2 * 0.5 + p.y_m * 0.5;
    const originY = h * 0.75;
    const sx = (y: number) => w / 2 - (y - camY) * scale;
    const sy = (x: number) => originY - (x - camX) * scale;

    c.fillStyle = '#5b7f4a';
    c.fillRect(0, 0, w, h);

    const r = course.road;
    c.fillStyle = '#55585d';
    c.fillRect(sx(r.y_max_m), sy(r.x_end_m), (r.y_max_m - r.y_min_m) * scale, (r.x_end_m - r.x_start_m) * scale);
    c.strokeStyle = '#f2f2f2';
    c.lineWidth = Math.max(1, 0.12 * scale);
    c.beginPath();
    for (const y of [r.y_min_m, r.y_max_m]) {
      c.moveTo(sx(y), sy(r.x_start_m));
      c.lineTo(sx(y), sy(r.x_end_m));
    }
    c.stroke();

    // Distance marks every 10 m.
    c.fillStyle = 'rgba(255,255,255,0.55)';
    c.font = '11px system-ui, sans-serif';
    c.textAlign = 'right';
    const x0 = Math.ceil((camX - ahead_m) / 10) * 10;
    for (let x = x0; x < camX + ahead_m * 1.5; x += 10) {
      if (x < r.x_start_m || x > r.x_end_m) continue;
      c.fillRect(sx(r.y_min_m) - 0, sy(x), 8, 1);
      c.fillText(`${x} m`, sx(r.y_min_m) + 34, sy(x) + 4);
    }

    // Start and finish lines.
    const lineAt = (x: number, checkered: boolean) => {
      const y0 = sx(r.y_max_m);
      const width = (r.y_max_m - r.y_min_m) * scale;
      const sq = Math.max(4, 0.5 * scale);
      if (!checkered) {
        c.fillStyle = '#fff';
        c.fillRect(y0, sy(x) - 1.5, width, 3);
        return;
      }
      for (let i = 0; i * sq < width; i++) {
        for (let j = 0; j < 2; j++) {
          c.fillStyle = (i + j) % 2 ? '#111' : '#fff';
          c.fillRect(y0 + i * sq, sy(x) - sq + j * sq, Math.min(sq, width - i * sq), sq);
        }
      }
    };
    lineAt(course.start.x_m, false);
    lineAt(course.finish_x_m, true);
    c.fillStyle = '#fff';
    c.font = 'bold 13px system-ui, sans-serif';
    c.textAlign = 'center';
    c.fillText('FINISH', w / 2, sy(course.finish_x_m) - Math.max(8, 0.7 * scale));

    // Cone-set areas with their pass side.
    course.cone_sets.forEach((s) => {
      c.fillStyle = 'rgba(255, 140, 0, 0.18)';
      c.fillRect(sx(s.y_max_m), sy(s.x_end_m), (s.y_max_m - s.y_min_m) * scale, (s.x_end_m - s.x_start_m) * scale);
      c.fillStyle = 'rgba(255,255,255,0.8)';
      c.font = '12px system-ui, sans-serif';
      c.textAlign = 'center';
      c.fillText(`${s.name} · pass ${s.pass}`, sx((s.y_min_m + s.y_max_m) / 2), sy(s.x_start_m) + 16);
    });

    // Cones (the served course always carries its cone radius; a marker never shrinks below 2.5 px).
    const cr = Math.max(2.5, (course.cone_radius_m ?? 0) * scale * 1.6);
    cones.forEach((cone, i) => {
      const X = sx(cone.y_m);
      const Y = sy(cone.x_m);
      if (Y < -10 || Y > h + 10) return;
      const isHit = this.hit.has(i);
      c.fillStyle = isHit ? '#e02424' : '#ff8c1a';
      c.beginPath();
      c.arc(X, Y, isHit ? cr * 1.3 : cr, 0, Math.PI * 2);
      c.fill();
      c.strokeStyle = isHit ? '#fff' : '#7a3b00';
      c.lineWidth = 1;
      c.stroke();
    });

    // The expert's path.
    if (this.ghost && this.ghost.length > 1) {
      c.strokeStyle = 'rgba(63, 185, 80, 0.85)';
      c.lineWidth = 2;
      c.setLineDash([6, 5]);
      c.beginPath();
      this.ghost.forEach((q, i) => (i ? c.lineTo(sx(q.y_m), sy(q.x_m)) : c.moveTo(sx(q.y_m), sy(q.x_m))));
      c.stroke();
      c.setLineDash([]);
    }

    // Trail.
    if (this.trail.length > 1) {
      c.strokeStyle = 'rgba(80, 200, 255, 0.8)';
      c.lineWidth = 2;
      c.beginPath();
      this.trail.forEach(([x, y], i) => (i ? c.lineTo(sx(y), sy(x)) : c.moveTo(sx(y), sy(x))));
      c.lineTo(sx(p.y_m), sy(p.x_m));
      c.stroke();
    }

    this.drawCar(c, sx(p.y_m), sy(p.x_m), p.heading_rad, road_wheel_angle_rad, scale);
  }

  private drawCar(c: CanvasRenderingContext2D, X: number, Y: number, heading: number, delta: number, scale: number): void {
    const g = this.geometry.car;
    const lf = g.cg_to_front_axle_m;
    const lr = g.cg_to_rear_axle_m;
    // Body from front bumper to rear bumper, in metres ahead of / behind the CG.
    const front = lf + g.front_overhang_m;
    const rear = g.length_m - front;
    c.save();
    c.translate(X, Y);
    // Course heading 0 points up the screen; CCW (left) is CCW on screen.
    c.rotate(-heading);
    c.scale(scale, scale);
    // Car frame: forward = −screen y, left = −screen x.
    const wheel = (fx: number, fy: number, steer: number) => {
      c.save();
      c.translate(-fy, -fx);
      c.rotate(-steer);
      c.fillStyle = '#111';
      c.fillRect(-0.12, -0.33, 0.24, 0.66);
      c.restore();
    };
    const half = g.width_m / 2;
    wheel(lf, half - 0.1, delta);
    wheel(lf, -half + 0.1, delta);
    wheel(-lr, half - 0.1, 0);
    wheel(-lr, -half + 0.1, 0);
    c.fillStyle = '#1f6feb';
    c.strokeStyle = '#fff';
    c.lineWidth = 0.08;
    c.beginPath();
    c.roundRect(-half, -front, g.width_m, front + rear, 0.35);
    c.fill();
    c.stroke();
    // Windscreen marks the front.
    c.fillStyle = '#a5d0ff';
    c.fillRect(-half + 0.2, -front + 0.9, g.width_m - 0.4, 0.55);
    c.restore();
  }
}
