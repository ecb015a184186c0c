//! A trainee's learning curves (`GET /api/progress`), one series per
//! course, guidance mode and speed band, as the server groups them.

import { api } from './client';
import type { ProgressView } from './types';

export function getProgress(trainee: string, signal?: AbortSignal): Promise<ProgressView> {
  return api<ProgressView>(`/api/progress?${new URLSearchParams({ trainee }).toString()}`, { signal });
}
