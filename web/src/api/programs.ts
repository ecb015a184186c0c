//! Training programs: the documents, enrolments, a trainee's next step and
//! a program's progress (`/api/programs*`). Which step comes next, and the
//! group statistics, are the server's: the browser shows them.

import { api } from './client';
import type { CreateSessionBody, CreateSessionResponse, EnrolBody, ProgramNext, ProgramProgress, ProgramView } from './types';

const base = (id: string) => `/api/programs/${encodeURIComponent(id)}`;

export function listPrograms(): Promise<ProgramView[]> {
  return api<ProgramView[]>('/api/programs');
}

export function getProgram(id: string): Promise<ProgramView> {
  return api<ProgramView>(base(id));
}

/** The JSON Schema of a program document. */
export function programSchema(): Promise<unknown> {
  return api<unknown>('/api/programs/schema');
}

/** Creates a program from a document as the instructor typed it: not checked here, the server validates it and says what is wrong. */
export function createProgram(doc: unknown): Promise<ProgramView> {
  return api<ProgramView>('/api/programs', { method: 'POST', body: doc });
}

export function deleteProgram(id: string): Promise<unknown> {
  return api<unknown>(base(id), { method: 'DELETE' });
}

export function enrol(id: string, trainee: string): Promise<ProgramView> {
  const body: EnrolBody = { trainee };
  return api<ProgramView>(`${base(id)}/enrolments`, { method: 'POST', body });
}

export function unenrol(id: string, trainee: string): Promise<unknown> {
  return api<unknown>(`${base(id)}/enrolments/${encodeURIComponent(trainee)}`, { method: 'DELETE' });
}

/** The next step of each program the trainee (the caller, or `trainee` for an instructor) is enrolled in. */
export function nextSteps(trainee?: string): Promise<ProgramNext[]> {
  const q = trainee ? `?${new URLSearchParams({ trainee }).toString()}` : '';
  return api<ProgramNext[]>(`/api/programs/next${q}`);
}

export function programProgress(id: string): Promise<ProgramProgress> {
  return api<ProgramProgress>(`${base(id)}/progress`);
}

/** Starts the trainee's next step of a program: the server picks course, guidance and speed. */
export function startProgramStep(programId: string, trainee?: string): Promise<CreateSessionResponse> {
  const body: CreateSessionBody = { mode: 'trainee', program: programId, ...(trainee ? { trainee } : {}) };
  return api<CreateSessionResponse>('/api/sessions', { method: 'POST', body });
}
