import { afterEach, beforeEach, describe, expect, it, vi } from 'vitest';
import type { ServerMsg } from '../src/api/types';
import { dispatchServerMsg, type ServerMsgHandlers } from '../src/api/ws';
import { SceneRenderer } from '../src/render/scene';
import { geometry } from './fixtures/served';

/** A 2D context that records every call with the fill style in force. */
function recordingCanvas(w = 400, h = 400) {
  const calls: Array<{ fn: string; args: unknown[]; fillStyle: unknown }> = [];
  const state: Record<string, unknown> = {};
  const ctx = new Proxy(state, {
    get: (t, k: string) => (k in t ? t[k] : (...args: unknown[]) => void calls.push({ fn: k, args, fillStyle: t.fillStyle })),
    set: (t, k: string, v) => ((t[k] = v), true),
  });
  const canvas = { clientWidth: w, clientHeight: h, width: 0, height: 0, getContext: () => ctx } as unknown as HTMLCanvasElement;
  return { canvas, calls };
}

const pose = { x_m: 0, y_m: 0, heading_rad: 0, wheel_angle_rad: 0, hand_angle_rad: null, expert_angle_rad: null, guidance_torque_nm: 0, speed_mps: 0 };

describe('the scene draws the served geometry', () => {
  beforeEach(() => vi.stubGlobal('window', { devicePixelRatio: 1 }));
  afterEach(() => vi.unstubAllGlobals());

  const coneArcs = (calls: ReturnType<typeof recordingCanvas>['calls']) =>
    calls.filter((c) => c.fn === 'arc').map((c) => ({ x: c.args[0] as number, y: c.args[1] as number, r: c.args[2] as number, fill: c.fillStyle }));

  it('puts every served cone on screen where the server says, and marks a hit by its event index', () => {
    const { canvas, calls } = recordingCanvas();
    const scene = new SceneRenderer(canvas, geometry);
    scene.markHit(1);
    scene.draw(pose);
    const arcs = coneArcs(calls);
    // The cone 500 m ahead is off screen; the other three are drawn in served order.
    expect(arcs).toHaveLength(3);
    expect(arcs.map((a) => a.fill)).toEqual(['#ff8c1a', '#e02424', '#ff8c1a']);
    expect(arcs[1]!.r).toBeGreaterThan(arcs[0]!.r);
    // Cone 0 is further ahead (up the screen) and further left than cone 1.
    expect(arcs[0]!.y).toBeLessThan(arcs[1]!.y);
    expect(arcs[0]!.x).toBeLessThan(arcs[1]!.x);
    expect(scene.hitCount).toBe(1);
  });

  it('forgets hits on reset', () => {
    const { canvas, calls } = recordingCanvas();
    const scene = new SceneRenderer(canvas, geometry);
    scene.markHit(0);
    scene.reset();
    scene.draw(pose);
    expect(coneArcs(calls).every((a) => a.fill === '#ff8c1a')).toBe(true);
  });

  it('outlines the car from the served dimensions', () => {
    const { canvas, calls } = recordingCanvas();
    new SceneRenderer(canvas, geometry).draw(pose);
    const body = calls.find((c) => c.fn === 'roundRect');
    const { car } = geometry;
    // Body in the car frame: from the front bumper (CG to axle plus overhang) to the rear one.
    expect(body?.args.slice(0, 4)).toEqual([-car.width_m / 2, -(car.cg_to_front_axle_m + car.front_overhang_m), car.width_m, car.length_m]);
  });

  it('takes new geometry from the meta frame', () => {
    const { canvas, calls } = recordingCanvas();
    const scene = new SceneRenderer(canvas, geometry);
    scene.setGeometry({ ...geometry, cones: geometry.cones.slice(0, 1) });
    scene.draw(pose);
    expect(coneArcs(calls)).toHaveLength(1);
  });
});

describe('server frames reach their handler', () => {
  const handlers = () => {
    const seen: ServerMsg[] = [];
    const on: ServerMsgHandlers = { state: (m) => seen.push(m), status: (m) => seen.push(m), meta: (m) => seen.push(m), summary: (m) => seen.push(m), error: (m) => seen.push(m) };
    return { on, seen };
  };
  it('meta carries the geometry', () => {
    const { on, seen } = handlers();
    dispatchServerMsg({ type: 'meta', geometry }, on);
    expect(seen).toEqual([{ type: 'meta', geometry }]);
  });
  it('ignores kinds this build does not know, and frames that are not messages', () => {
    const { on, seen } = handlers();
    for (const raw of [{ type: 'future' }, { type: 'toString' }, null, 3, 'state', {}]) dispatchServerMsg(raw, on);
    expect(seen).toEqual([]);
  });
});
