//! Session list and detail calls, a session's served geometry (course,
//! cones in hit-event order, car) and the expert's path on its course: the
//! browser draws what the server says and never re-derives it.

import { api, ApiError, errorText } from './client';
import type { ExpertPath, Geometry, SessionInfo } from './types';

export interface SessionFilter {
  trainee?: string;
  mode?: string;
  since?: string;
  until?: string;
  live?: boolean;
  course?: string;
  guidance?: string;
  /** Only passed (true) or only failed (false) runs. */
  passed?: boolean;
  /** Only assisted (true) or only unassisted (false) runs. */
  assisted?: boolean;
  /** Only the runs of this program (id). */
  program?: string;
}

export function sessionQuery(f: SessionFilter): string {
  const q = new URLSearchParams();
  if (f.trainee) q.set('trainee', f.trainee);
  if (f.mode) q.set('mode', f.mode);
  if (f.since) q.set('since', f.since);
  if (f.until) q.set('until', f.until);
  if (f.live) q.set('live', 'true');
  if (f.course) q.set('course', f.course);
  if (f.guidance) q.set('guidance', f.guidance);
  if (f.passed != null) q.set('passed', String(f.passed));
  if (f.assisted != null) q.set('assisted', String(f.assisted));
  if (f.program) q.set('program', f.program);
  const s = q.toString();
  return s ? `?${s}` : '';
}

export function listSessions(f: SessionFilter = {}, signal?: AbortSignal): Promise<SessionInfo[]> {
  return api<SessionInfo[]>(`/api/sessions${sessionQuery(f)}`, { signal });
}

export function getSession(id: string): Promise<SessionInfo> {
  return api<SessionInfo>(`/api/sessions/${encodeURIComponent(id)}`);
}

/** Geometry already served for a session (it never changes for a session). */
const geometries = new Map<string, Geometry>();

/** Keeps geometry the server sent with another response (the 201 of `POST /api/sessions`). */
export function rememberGeometry(id: string, g: Geometry): void {
  geometries.set(id, g);
}

/** What to draw for a session: from an earlier response if there was one, else `GET /api/sessions/{id}/geometry`. */
export async function getGeometry(id: string): Promise<Geometry> {
  const known = geometries.get(id);
  if (known) return known;
  const g = await api<Geometry>(`/api/sessions/${encodeURIComponent(id)}/geometry`);
  geometries.set(id, g);
  return g;
}

/** Expert paths asked for (the server drives the expert to make one: ask once per session). */
const expertPaths = new Map<string, Promise<ExpertPath>>();

/** The path the expert d1 drives on the session's course at its speed (`GET /api/sessions/{id}/expert-path`). */
export function getExpertPath(id: string): Promise<ExpertPath> {
  let p = expertPaths.get(id);
  if (!p) {
    p = api<ExpertPath>(`/api/sessions/${encodeURIComponent(id)}/expert-path`);
    p.catch(() => expertPaths.delete(id));
    expertPaths.set(id, p);
  }
  return p;
}

/**
 * Whether a session's WebSocket can never come back: the session is over
 * on the server (a restart ends live sessions), gone, or not ours. `null`
 * while the server cannot be asked (it is down: keep retrying).
 */
export async function sessionGone(id: string): Promise<{ gone: true; why: string; state?: string } | { gone: false } | null> {
  try {
    const s = await getSession(id);
    return s.live ? { gone: false } : { gone: true, why: `This session is ${s.state} on the server`, state: s.state };
  } catch (e) {
    if (e instanceof ApiError && e.status >= 400 && e.status < 500) return { gone: true, why: errorText(e) };
    return null;
  }
}
