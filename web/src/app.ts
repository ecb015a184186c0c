//! Who is using the app (`GET /api/me`), shared by every page.

import { api, ApiError } from './api/client';
import type { Me } from './api/types';

let me: Me | null = null;

export async function loadMe(): Promise<Me> {
  me = await api<Me>('/api/me');
  return me;
}

export function currentUser(): Me | null {
  return me;
}

export function isInstructor(): boolean {
  return me?.role === 'instructor';
}

export function forgetMe(): void {
  me = null;
}

export function needsSignIn(e: unknown): boolean {
  return e instanceof ApiError && (e.code === 'unauthorized' || e.status === 401);
}
