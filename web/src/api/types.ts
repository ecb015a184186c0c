//! PROVISIONAL until the server's OpenAPI exists: replaced by aliases into
//! the generated `schema.d.ts`.
import type { CourseDef } from '../lib/course';

export interface CarMsg { x_m: number; y_m: number; heading_rad: number; speed_mps: number; lateral_velocity_mps: number; yaw_rate_radps: number; lateral_accel_mps2: number; road_wheel_angle_rad: number }
export interface WheelMsg { angle_rad: number; rate_radps: number; hand_torque_nm: number; guidance_torque_nm: number; align_torque_nm: number }
export interface InputMsg { hand_angle_rad?: number | null; throttle: number; brake: number; speed_command_mps?: number | null }
export type Event =
  | { kind: 'cone_hit'; cone: number; set?: number | null; x_m: number; y_m: number }
  | { kind: 'set_entered'; set: number }
  | { kind: 'off_road' }
  | { kind: 'finished' }
  | { kind: 'watchdog'; state: string }
  | { kind: 'control'; command: string };
export interface TickRecord { tick: number; time_s: number; car: CarMsg; wheel: WheelMsg; input: InputMsg; features: number[]; expert_angle_rad?: number | null; authority: number; events: Event[] }
export interface SummaryRecord { completed: boolean; ticks: number; duration_s: number; cones_hit: number; sets_entered: number; off_road_ticks: number; speed_min_mps: number; speed_max_mps: number; peak_wheel_angle_rad: number; peak_lateral_accel_mps2: number; metrics: Record<string, number> }
export type SessionState = 'created' | 'running' | 'paused' | 'finished' | 'aborted';
export interface SessionInfo { id: string; trainee: string; mode: string; course: string; created_at: string; state: SessionState; live: boolean; settings?: unknown; summary?: SummaryRecord | null }
export interface CreateSessionResponse { id: string; ws_url: string; session: SessionInfo }
export interface Me { name: string; role: 'instructor' | 'trainee' }
export interface CourseEntry { name: string; course: CourseDef }
export interface TrialResult { session_id: string; [k: string]: unknown }
export interface RunInfo { id: string; status: 'running' | 'done' | 'failed'; trials_done: number; trials: TrialResult[]; summary?: unknown; error?: string | null }
export type ServerMsg =
  | { type: 'state'; session_state: SessionState; lap_time_s: number; cones_hit: number; tick: TickRecord }
  | { type: 'status'; session_state: SessionState; reason?: string | null }
  | { type: 'summary'; summary: SummaryRecord }
  | { type: 'error'; code: string; message: string };
