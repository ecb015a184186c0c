//! Smooth 60 fps drawing from 30 Hz state frames: frames are buffered with
//! their arrival time and the view is drawn one frame period in the past,
//! interpolating between the two frames that straddle that moment.

export interface Pose {
  x_m: number;
  y_m: number;
  heading_rad: number;
  wheel_angle_rad: number;
  hand_angle_rad: number | null;
  expert_angle_rad: number | null;
  guidance_torque_nm: number;
  speed_mps: number;
}

interface Sample {
  /** Simulation time of the frame, s. */
  t_s: number;
  pose: Pose;
}

/** Shortest signed difference b − a of two angles, rad, in (−π, π]. */
export function angleDiff(a: number, b: number): number {
  let d = (b - a) % (2 * Math.PI);
  if (d > Math.PI) d -= 2 * Math.PI;
  if (d <= -Math.PI) d += 2 * Math.PI;
  return d;
}

const lerp = (a: number, b: number, u: number): number => a + (b - a) * u;
const lerpOpt = (a: number | null, b: number | null, u: number): number | null =>
  a == null || b == null ? (u < 0.5 ? a : b) : lerp(a, b, u);

export function lerpPose(a: Pose, b: Pose, u: number): Pose {
  return {
    x_m: lerp(a.x_m, b.x_m, u),
    y_m: lerp(a.y_m, b.y_m, u),
    heading_rad: a.heading_rad + angleDiff(a.heading_rad, b.heading_rad) * u,
    wheel_angle_rad: lerp(a.wheel_angle_rad, b.wheel_angle_rad, u),
    hand_angle_rad: lerpOpt(a.hand_angle_rad, b.hand_angle_rad, u),
    expert_angle_rad: lerpOpt(a.expert_angle_rad, b.expert_angle_rad, u),
    guidance_torque_nm: lerp(a.guidance_torque_nm, b.guidance_torque_nm, u),
    speed_mps: lerp(a.speed_mps, b.speed_mps, u),
  };
}

/**
 * A short buffer of frames keyed by simulation time, with a playback clock
 * that follows the newest frame `delay_s` behind, so rendering at any rate
 * always has two frames to interpolate between. The clock is slaved to the
 * wall clock between frames and snaps when it drifts (pause, reset, lag).
 */
export class FrameInterpolator {
  private samples: Sample[] = [];
  /** Playback time in simulation seconds and the wall time it was set. */
  private clock: { sim_s: number; wall_ms: number } | null = null;

  constructor(
    private readonly delay_s = 1 / 30,
    private readonly maxSamples = 8,
    /** Snap the clock when it is further than this from where it should be. */
    private readonly snap_s = 0.25,
  ) {}

  push(t_s: number, pose: Pose, wall_ms: number): void {
    const last = this.samples[this.samples.length - 1];
    if (last && t_s < last.t_s) this.samples = []; // reset or new run: time went back
    if (last && t_s === last.t_s) this.samples.pop();
    this.samples.push({ t_s, pose });
    if (this.samples.length > this.maxSamples) this.samples.shift();
    const target = t_s - this.delay_s;
    const now = this.simTime(wall_ms);
    if (now == null || Math.abs(now - target) > this.snap_s) this.clock = { sim_s: target, wall_ms };
    else this.clock = { sim_s: now + (target - now) * 0.1, wall_ms }; // gentle drift correction
  }

  clear(): void {
    this.samples = [];
    this.clock = null;
  }

  private simTime(wall_ms: number): number | null {
    return this.clock ? this.clock.sim_s + (wall_ms - this.clock.wall_ms) / 1000 : null;
  }

  /** The pose to draw at `wall_ms`; null before the first frame. */
  sample(wall_ms: number): Pose | null {
    const n = this.samples.length;
    if (n === 0) return null;
    const first = this.samples[0]!;
    const last = this.samples[n - 1]!;
    const t = this.simTime(wall_ms) ?? last.t_s;
    if (n === 1 || t <= first.t_s) return first.pose;
    if (t >= last.t_s) return last.pose; // no extrapolation: hold the newest frame
    for (let i = n - 1; i > 0; i--) {
      const a = this.samples[i - 1]!;
      const b = this.samples[i]!;
      if (t >= a.t_s) {
        const span = b.t_s - a.t_s;
        return lerpPose(a.pose, b.pose, span > 0 ? (t - a.t_s) / span : 1);
      }
    }
    return last.pose;
  }
}
