//! The one place where the course frame meets three.js's frame.
//!
//! Course frame (ISO 8855, as on the wire): x forward along the course, y to
//! the left, z up; heading from +x, counter-clockwise seen from above, rad.
//! three.js: y up, right-handed, a camera looks down its own −z.
//!
//! The map is the rotation of −90° about x: three (X, Y, Z) = course
//! (x, z, −y). It is a proper rotation (no mirror), so a heading ψ about
//! course +z is the same angle ψ about three's +Y. Nothing else in the app
//! converts between the two frames; this module must stay free of three.js
//! so that it is tested on its own.

/** A point and a yaw in three.js's frame. */
export interface ThreePlacement {
  x: number;
  y: number;
  z: number;
  /** Rotation about three's +Y, rad (an `Object3D.rotation.y`). */
  yaw_rad: number;
}

/** Where a course point (`z_m` above the ground) with heading `heading_rad` goes in three.js's frame. */
export function threeFromCourse(x_m: number, y_m: number, z_m = 0, heading_rad = 0): ThreePlacement {
  return { x: x_m, y: z_m, z: -y_m, yaw_rad: heading_rad };
}

/**
 * Yaw (about three's +Y, in the car's frame) that turns a three.js camera,
 * which looks down its −Z, to look along the car's forward +x; and the one
 * that looks back along −x (the mirror).
 */
export const CAMERA_YAW_FORWARD_RAD = -Math.PI / 2;
export const CAMERA_YAW_BACKWARD_RAD = Math.PI / 2;
