//! Built-in courses from the server, cached for the page's lifetime.

import { api } from './client';
import type { CourseEntry } from './types';
import type { CourseDef } from '../lib/course';

let cache: Promise<CourseEntry[]> | null = null;

export function listCourses(): Promise<CourseEntry[]> {
  cache ??= api<CourseEntry[]>('/api/courses').catch((e: unknown) => {
    cache = null;
    throw e;
  });
  return cache;
}

/** The course of a session: inline in its settings, else the built-in of that name. */
export async function resolveCourse(name: string, settings: unknown): Promise<CourseDef> {
  const inline = (settings as { course?: unknown } | null | undefined)?.course;
  if (inline && typeof inline === 'object' && 'cone_sets' in inline) return inline as CourseDef;
  const all = await listCourses();
  const found = all.find((c) => c.name === name) ?? all[0];
  if (!found) throw new Error(`the server has no course "${name}"`);
  return found.course as CourseDef;
}
