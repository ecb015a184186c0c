//! Unit conversion at the UI edge. Everything inside the app is SI and
//! radians (as on the wire); only labels and inputs show km/h and degrees.

export const RAD_PER_DEG = Math.PI / 180;
export const MPS_PER_KMH = 1 / 3.6;

export const degFromRad = (rad: number): number => rad / RAD_PER_DEG;
export const radFromDeg = (deg: number): number => deg * RAD_PER_DEG;
export const kmhFromMps = (mps: number): number => mps * 3.6;
export const mpsFromKmh = (kmh: number): number => kmh * MPS_PER_KMH;

/** `m:ss.s` for a lap time in seconds; "–" for a missing value. */
export function formatLapTime(s: number | null | undefined): string {
  if (s == null || !Number.isFinite(s)) return '–';
  const sign = s < 0 ? '-' : '';
  const a = Math.abs(s);
  const m = Math.floor(a / 60);
  const rest = a - m * 60;
  return `${sign}${m}:${rest.toFixed(1).padStart(4, '0')}`;
}

/** A number with fixed decimals, or "–" when missing or not finite. */
export function fmt(v: number | null | undefined, digits = 1): string {
  return v == null || !Number.isFinite(v) ? '–' : v.toFixed(digits);
}

export const clamp = (v: number, lo: number, hi: number): number => Math.min(hi, Math.max(lo, v));
