//! The run score shown to the trainee at the end, 0–100. It rewards what the
//! course is about — no cones, a line close to the expert's, staying on the
//! road, finishing — and is computed from the server's summary so every page
//! shows the same number for the same run.

export interface ScoreInput {
  completed: boolean;
  cones_hit: number;
  off_road_ticks: number;
  /** RMS wheel-angle error against the expert, deg; null when no expert ran. */
  rms_error_vs_expert_deg: number | null;
}

/** Points lost per cone hit. */
export const CONE_PENALTY = 10;
/** Points lost per degree of RMS error against the expert (above a 2° free band). */
export const ERROR_PENALTY_PER_DEG = 1.5;
export const ERROR_FREE_DEG = 2;
/** Points lost per second off the road (30 ticks). */
export const OFF_ROAD_PENALTY_PER_S = 5;
/** Points lost for not reaching the finish line. */
export const UNFINISHED_PENALTY = 30;

export function score(s: ScoreInput): number {
  let p = 100;
  p -= CONE_PENALTY * s.cones_hit;
  if (s.rms_error_vs_expert_deg != null && Number.isFinite(s.rms_error_vs_expert_deg)) {
    p -= ERROR_PENALTY_PER_DEG * Math.max(0, s.rms_error_vs_expert_deg - ERROR_FREE_DEG);
  }
  p -= (OFF_ROAD_PENALTY_PER_S * s.off_road_ticks) / 30;
  if (!s.completed) p -= UNFINISHED_PENALTY;
  return Math.round(Math.max(0, Math.min(100, p)));
}
