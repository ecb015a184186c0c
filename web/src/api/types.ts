//! Names for the generated API types (`schema.d.ts`, from the server's
//! OpenAPI document via `npm run gen:types`). Nothing here is written by
//! hand except the aliases.
import type { components } from './schema';

type S = components['schemas'];

export type CarMsg = S['CarMsg'];
export type WheelMsg = S['WheelMsg'];
export type InputMsg = S['InputMsg'];
export type Event = S['Event'];
export type TickRecord = S['TickRecord'];
export type MetaRecord = S['MetaRecord'];
export type SummaryRecord = S['SummaryRecord'];
export type SessionState = S['SessionState'];
export type SessionInfo = S['SessionView'];
export type SessionSettings = S['SessionSettings'];
export type Mode = S['Mode'];
export type ExpertChoice = S['ExpertChoice'];
export type DriverChoice = S['DriverChoice'];
export type GuidanceChoice = S['GuidanceChoice'];
export type CreateSessionBody = S['CreateSession'];
export type CreateSessionResponse = S['CreatedSession'];
export type Me = S['Caller'];
export type CourseEntry = S['NamedCourse'];
export type Course = S['Course'];
/** A built-in course's name (the server lists them at `/api/courses`). */
export type CourseName = Extract<S['CourseChoice'], string>;
export type Geometry = S['Geometry'];
export type Trace = S['Trace'];
export type ExpertPath = S['ExpertPath'];
export type PathPoint = S['PathPoint'];
export type CreateRunBody = S['CreateRun'];
export type RunStarted = S['RunStarted'];
export type RunInfo = S['RunView'];
export type TrialResult = S['TrialResult'];
export type BatchSummary = S['BatchSummary'];
export type ServerMsg = S['ServerMsg'];
export type ClientMsg = S['ClientMsg'];
export type ErrorBody = S['ErrorBody'];
export type Verdict = S['Verdict'];
export type FailReason = S['FailReason'];
export type FailKind = FailReason['kind'];
export type Assistance = S['Assistance'];
export type GuidanceSpec = S['GuidanceSpec'];
export type SpeedSpec = S['SpeedSpec'];
export type GuidanceMode = S['GuidanceChoice'];
export type ProgressView = S['Progress'];
export type Series = S['Series'];
export type CurvePoint = S['CurvePoint'];
export type StepKind = S['StepKind'];
export type Step = S['Step'];
export type Program = S['Program'];
export type ProgramView = S['ProgramView'];
export type NextStep = S['NextStepView'];
export type ProgramNext = S['ProgramNext'];
export type StepState = S['StepState'];
export type TestScores = S['TestScores'];
export type Comparison = S['Comparison'];
export type Estimate = S['Estimate'];
export type CreateStudyBody = S['CreateStudy'];
export type StudyResult = S['StudyResult'];
export type GroupResult = S['GroupResult'];
export type StepResult = S['StepResult'];
export type GroupScores = S['GroupScores'];
export type GroupComparison = S['GroupComparison'];
export type TraineeProgress = S['TraineeInProgram'];
export type ProgramProgress = S['ProgramProgress'];
export type EnrolBody = S['EnrolRequest'];
