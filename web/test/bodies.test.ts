import { describe, expect, it } from 'vitest';
import { sessionQuery } from '../src/api/sessions';
import type { SessionInfo, SummaryRecord } from '../src/api/types';
import { modeLabel } from '../src/views/drive/hud';
import { torqueMaxOf } from '../src/views/drive/session';
import { createBody } from '../src/views/drive/setup';
import { metricRows } from '../src/views/review';
import { runBody, trialMetrics } from '../src/views/runs';
import { settings } from './fixtures/served';

const summary = (over: Partial<SummaryRecord> = {}): SummaryRecord => ({
  completed: true, ticks: 300, duration_s: 10, cones_hit: 1, sets_entered: 0, off_road_ticks: 0,
  speed_min_mps: 5, speed_max_mps: 10, peak_wheel_angle_rad: 1, peak_lateral_accel_mps2: 3,
  metrics: { rms_error_vs_expert_deg: 4, mean_authority: 0.5, cones_hit: 1, torque_limit_hits: 2 }, ...over,
});

describe('request bodies as the server takes them', () => {
  it('session: guidance and speed choices', () => {
    const base = { trainee: 'ana', course: 'slalom', kmh: 40, seed: 3, expert: 'cnn' } as const;
    expect(createBody({ ...base, guidance: 'fading', speed: 'pedals' })).toEqual({
      mode: 'trainee', trainee: 'ana', course: 'slalom', guidance: { mode: 'fading' }, speed: { kind: 'pedals', initial_speed_mps: 0 }, seed: 3, expert: 'cnn',
    });
    expect(createBody({ ...base, guidance: 'half', speed: 'constant' })).toMatchObject({ guidance: { mode: 'fixed', authority: 0.5 }, speed: { kind: 'constant', kmh: 40 } });
    expect(createBody({ ...base, guidance: 'off', speed: 'random' })).toMatchObject({ guidance: { mode: 'off' }, speed: { kind: 'random', seed: 3 } });
  });
  it("session with a physical wheel: guidance's τ_max within the wheel's peak", () => {
    const base = { trainee: 'ana', course: 'slalom', kmh: 40, seed: 3, expert: 'd1', guidance: 'fixed', speed: 'pedals' } as const;
    expect(createBody({ ...base, wheel: 'physical', wheelPeakNm: 2.2 })).toMatchObject({ wheel: 'physical', guidance: { mode: 'fixed', authority: 1, torque_max_nm: 2.2 } });
    expect(createBody({ ...base, wheel: 'physical', wheelPeakNm: 8 }).guidance).toEqual({ mode: 'fixed', authority: 1, torque_max_nm: 3 });
    expect(createBody({ ...base, wheel: 'simulated', wheelPeakNm: 2.2 }).guidance).toEqual({ mode: 'fixed', authority: 1 });
    expect(createBody({ ...base, wheel: 'physical', wheelPeakNm: Number.NaN }).guidance).toEqual({ mode: 'fixed', authority: 1 });
  });
  it('run: driver and guidance only for simulated trainees', () => {
    const c = { course: 'slalom', trials: 2, driver: 'novice', guidance: 'fading', speed: 'random', kmh: 40, seed: 1, expert: 'd1' } as const;
    expect(runBody({ ...c, mode: 'autopilot' })).toEqual({ course: 'slalom', trials: 2, mode: 'autopilot', speed: { kind: 'random' }, seed: 1, expert: 'd1' });
    expect(runBody({ ...c, mode: 'trainee', speed: 'constant' })).toMatchObject({ driver: 'novice', guidance: 'fading', speed: { kind: 'constant', kmh: 40 } });
  });
  it('session filters become query parameters', () => {
    expect(sessionQuery({})).toBe('');
    expect(sessionQuery({ trainee: 'a b', mode: 'trainee', live: true })).toBe('?trainee=a+b&mode=trainee&live=true');
    expect(sessionQuery({ course: 'iso3888-2', guidance: 'off', passed: false, assisted: true, program: 'p1' })).toBe('?course=iso3888-2&guidance=off&passed=false&assisted=true&program=p1');
    expect(sessionQuery({ passed: true, assisted: false })).toBe('?passed=true&assisted=false');
  });
});

describe('what the dashboard shows', () => {
  it('metric rows: summary fields in display units, named metrics once', () => {
    const rows = new Map(metricRows(summary()));
    expect(rows.get('speed min–max, km/h')).toBe('18.0 – 36.0');
    expect(rows.get('RMS error vs expert, °')).toBe('4.00');
    expect(rows.get('torque-limit hits')).toBe('2');
    expect([...rows.keys()].filter((k) => k.startsWith('cones hit'))).toHaveLength(1);
  });
  it('metric rows: the server\'s verdict, score and assistance; "not judged" for an old recording', () => {
    const judged = new Map(metricRows(summary({
      verdict: { passed: false, completed: false, reasons: [{ kind: 'not_finished', time_s: 10, x_m: 50, y_m: 0, text: 'did not reach the finish line' }], omitted: 0 },
      assistance: { hands_off_s: 4, guidance_work_share: 0.8, assisted: true },
      score: 12,
    })));
    expect([judged.get('verdict'), judged.get('score'), judged.get('completed'), judged.get('hands off'), judged.get('assisted')]).toEqual(['fail', '12', 'no', '4.0 s', 'yes']);
    const old = new Map(metricRows(summary()));
    expect([old.get('verdict'), old.get('score'), old.get('completed'), old.get('hands off')]).toEqual(['not judged', '—', 'not judged (finish line crossed)', '—']);
  });
  it('trial metrics by their CLI names', () => {
    expect(trialMetrics({ cones_hit: 2, completed: true } as never)['cones_hit']).toBe(2);
  });
});

describe('typed session settings', () => {
  it('torque max is the envelope in force, 3 N·m only without one', () => {
    expect(torqueMaxOf(settings)).toBe(2.5);
    expect(torqueMaxOf({ ...settings, guidance: { ...settings.guidance, envelope: undefined } })).toBe(3);
  });
  it('mode label: the mode and, except for a demo, the guidance kind', () => {
    expect(modeLabel({ mode: 'trainee', settings })).toBe('trainee · fading');
    expect(modeLabel({ mode: 'demo', settings: { ...settings, mode: 'demo', guidance: { mode: { kind: 'off' } } } })).toBe('demo');
    expect(modeLabel({ mode: 'autopilot', settings: { ...settings, guidance: {} } })).toBe('autopilot');
  });
});
