//! The pieces of the driver's-eye scene that do not move: flat course
//! shapes (road, paint, areas) as geometry in three.js's frame, the
//! expert's ribbon, the finish checker and grass textures, the sky dome,
//! and the sizes and colours they are drawn with. Course coordinates go in
//! through `threeFromCourse` only; nothing here knows the camera or the car.

import {
  BackSide,
  BufferGeometry,
  Color,
  DataTexture,
  Float32BufferAttribute,
  LinearMipmapLinearFilter,
  Mesh,
  MeshBasicMaterial,
  NearestFilter,
  RepeatWrapping,
  RGBAFormat,
  SphereGeometry,
  SRGBColorSpace,
} from 'three';
import type { PathPoint } from '../api/types';
import { threeFromCourse } from './frame';

// --- Drawing-only sizes of things the course gives as points or lines.
/** Cone height, m (the served course gives the base radius, which the server's collision uses). */
export const CONE_HEIGHT_M = 0.5;
/** Painted line width (road edges, start line, gates), m. */
export const LINE_WIDTH_M = 0.15;
/** Ghost path ribbon width, m. */
export const GHOST_WIDTH_M = 0.35;
/** Finish gantry: post height and banner depth, m. */
export const GANTRY_HEIGHT_M = 4.2;
export const BANNER_HEIGHT_M = 0.7;
/** Grass extends this far around the road, m (beyond it the fog hides the edge). */
export const GROUND_MARGIN_M = 1500;
/** Sky dome radius, m (inside the camera's far plane). */
export const SKY_RADIUS_M = 1800;

export const COLORS = {
  sky: 0x4f86c6,
  horizon: 0xc9dbe8,
  grass: 0x5b7f4a,
  road: 0x55585d,
  paint: 0xf2f2f2,
  setArea: 0xff8c00,
  cone: 0xff8c1a,
  coneHit: 0xe02424,
  body: 0x3b7ddd,
  dash: 0x262a31,
  ghost: 0x3fb950,
  mirrorFrame: 0x0b0d10,
  post: 0x9aa3ad,
};

/** Two triangles per axis-aligned course rectangle [x0, x1] × [y0, y1] at height z, in one geometry. */
export function flatRects(rects: ReadonlyArray<readonly [number, number, number, number]>, z_m: number, uvScale?: { u_m: number; v_m: number }): BufferGeometry {
  const pos: number[] = [];
  const uv: number[] = [];
  for (const [x0, x1, y0, y1] of rects) {
    const corners = [[x0, y0], [x1, y0], [x1, y1], [x0, y0], [x1, y1], [x0, y1]] as const;
    for (const [x, y] of corners) {
      const p = threeFromCourse(x, y, z_m);
      pos.push(p.x, p.y, p.z);
      if (uvScale) uv.push((y - y0) / uvScale.u_m, (x - x0) / uvScale.v_m);
    }
  }
  const g = new BufferGeometry();
  g.setAttribute('position', new Float32BufferAttribute(pos, 3));
  if (uvScale) g.setAttribute('uv', new Float32BufferAttribute(uv, 2));
  return g;
}

/** A ribbon of width `w_m` along a course path (left and right of each point, across its heading). */
export function ribbon(points: readonly PathPoint[], w_m: number, z_m: number): BufferGeometry {
  const pos: number[] = [];
  const side = (p: PathPoint, s: number) => threeFromCourse(p.x_m - Math.sin(p.heading_rad) * s, p.y_m + Math.cos(p.heading_rad) * s, z_m);
  for (let i = 1; i < points.length; i++) {
    const a = points[i - 1]!;
    const b = points[i]!;
    const al = side(a, w_m / 2), ar = side(a, -w_m / 2), bl = side(b, w_m / 2), br = side(b, -w_m / 2);
    for (const p of [ar, br, bl, ar, bl, al]) pos.push(p.x, p.y, p.z);
  }
  const g = new BufferGeometry();
  g.setAttribute('position', new Float32BufferAttribute(pos, 3));
  return g;
}

/** A two-by-two checker (a finish line), repeating. */
export function checkerTexture(): DataTexture {
  const d = new Uint8Array([17, 17, 17, 255, 255, 255, 255, 255, 255, 255, 255, 255, 17, 17, 17, 255]);
  const t = new DataTexture(d, 2, 2, RGBAFormat);
  t.wrapS = t.wrapT = RepeatWrapping;
  t.magFilter = NearestFilter;
  t.minFilter = NearestFilter;
  t.colorSpace = SRGBColorSpace;
  t.needsUpdate = true;
  return t;
}

/** Grass with a faint fixed speckle, so that speed shows on the ground. */
export function grassTexture(): DataTexture {
  const n = 64;
  const d = new Uint8Array(n * n * 4);
  let seed = 12345;
  const rnd = () => ((seed = (seed * 1103515245 + 12345) & 0x7fffffff) / 0x7fffffff);
  const rgb = [(COLORS.grass >> 16) & 255, (COLORS.grass >> 8) & 255, COLORS.grass & 255] as const; // sRGB, as the texture is
  for (let i = 0; i < n * n; i++) {
    const k = 0.85 + rnd() * 0.3;
    d[i * 4] = Math.min(255, rgb[0] * k);
    d[i * 4 + 1] = Math.min(255, rgb[1] * k);
    d[i * 4 + 2] = Math.min(255, rgb[2] * k);
    d[i * 4 + 3] = 255;
  }
  const t = new DataTexture(d, n, n, RGBAFormat);
  t.wrapS = t.wrapT = RepeatWrapping;
  t.magFilter = NearestFilter;
  t.minFilter = LinearMipmapLinearFilter;
  t.generateMipmaps = true;
  t.colorSpace = SRGBColorSpace;
  t.needsUpdate = true;
  return t;
}

/** A sky dome shading from the horizon colour to the zenith colour (drawn behind everything, without fog). */
export function skyDome(): Mesh {
  const g = new SphereGeometry(SKY_RADIUS_M, 24, 6, 0, Math.PI * 2, 0, Math.PI / 2); // above the horizon only: the ground hides the rest
  const pos = g.getAttribute('position');
  const colors: number[] = [];
  const sky = new Color(COLORS.sky);
  const horizon = new Color(COLORS.horizon);
  const c = new Color();
  for (let i = 0; i < pos.count; i++) {
    const up = Math.max(0, pos.getY(i) / SKY_RADIUS_M);
    c.copy(horizon).lerp(sky, Math.pow(up, 0.6));
    colors.push(c.r, c.g, c.b);
  }
  g.setAttribute('color', new Float32BufferAttribute(colors, 3));
  const m = new Mesh(g, new MeshBasicMaterial({ vertexColors: true, side: BackSide, fog: false, depthWrite: false }));
  m.renderOrder = -10;
  return m;
}
