import { describe, expect, it } from 'vitest';
import { FrameInterpolator, angleDiff, lerpPose, type Pose } from '../src/lib/interp';

const pose = (x: number, heading = 0): Pose => ({ x_m: x, y_m: 0, heading_rad: heading, wheel_angle_rad: x / 10, hand_angle_rad: null, expert_angle_rad: 0.1, guidance_torque_nm: x, speed_mps: 10 });

describe('frame interpolation', () => {
  it('takes the short way round for headings', () => {
    expect(angleDiff(3.1, -3.1)).toBeCloseTo(2 * Math.PI - 6.2);
    expect(lerpPose(pose(0, 3.1), pose(1, -3.1), 0.5).heading_rad).toBeCloseTo(Math.PI, 2);
  });
  it('draws one frame behind, between the two frames that straddle that time', () => {
    const f = new FrameInterpolator(1 / 30);
    f.push(0, pose(0), 1000);
    f.push(1 / 30, pose(1), 1000 + 1000 / 30);
    // At the arrival of frame 2 the clock sits one frame back: frame 1.
    expect(f.sample(1000 + 1000 / 30)!.x_m).toBeCloseTo(0, 1);
    // Half a frame later: half way.
    expect(f.sample(1000 + 1000 / 30 + 1000 / 60)!.x_m).toBeCloseTo(0.5, 1);
  });
  it('holds the newest frame instead of extrapolating', () => {
    const f = new FrameInterpolator(1 / 30);
    f.push(0, pose(0), 0);
    f.push(1 / 30, pose(1), 33);
    expect(f.sample(5000)!.x_m).toBe(1);
  });
  it('starts over when time goes back (reset)', () => {
    const f = new FrameInterpolator(1 / 30);
    f.push(5, pose(50), 0);
    f.push(5 + 1 / 30, pose(51), 33);
    f.push(0, pose(0), 66);
    expect(f.sample(66)!.x_m).toBe(0);
  });
  it('is empty before the first frame', () => {
    expect(new FrameInterpolator().sample(0)).toBeNull();
  });
});
