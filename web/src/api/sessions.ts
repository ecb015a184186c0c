//! Session list and detail calls.

import { api } from './client';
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
