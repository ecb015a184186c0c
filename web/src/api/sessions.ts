//! Session list and detail calls.

import { api, ApiError, errorText } from './client';
import type { SessionInfo } from './types';

export interface SessionFilter {
  trainee?: string;
  mode?: string;
  since?: string;
  until?: string;
  live?: boolean;
}

export function sessionQuery(f: SessionFilter): string {
  const q = new URLSearchParams();
  if (f.trainee) q.set('trainee', f.trainee);
  if (f.mode) q.set('mode', f.mode);
  if (f.since) q.set('since', f.since);
  if (f.until) q.set('until', f.until);
  if (f.live) q.set('live', 'true');
  const s = q.toString();
  return s ? `?${s}` : '';
}

export function listSessions(f: SessionFilter = {}, signal?: AbortSignal): Promise<SessionInfo[]> {
  return api<SessionInfo[]>(`/api/sessions${sessionQuery(f)}`, { signal });
}

export function getSession(id: string): Promise<SessionInfo> {
  return api<SessionInfo>(`/api/sessions/${encodeURIComponent(id)}`);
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
