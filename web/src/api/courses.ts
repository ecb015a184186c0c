//! Built-in courses from the server (for the course pickers), cached for the
//! page's lifetime. What a session's course looks like comes with the
//! session (`getGeometry` in `sessions.ts`), not from here.

import { api } from './client';
import type { CourseEntry } from './types';

let cache: Promise<CourseEntry[]> | null = null;

export function listCourses(): Promise<CourseEntry[]> {
  cache ??= api<CourseEntry[]>('/api/courses').catch((e: unknown) => {
    cache = null;
    throw e;
  });
  return cache;
}
