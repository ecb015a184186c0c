import { describe, expect, it } from 'vitest';
import type { FailReason, SummaryRecord } from '../src/api/types';
import { MISSING, assistanceBrief, assistanceRows, isAssisted, percent, reasonLine, reasonLines, reasonPlace, scoreText, verdictTitle, verdictWord } from '../src/lib/verdict';

const base: SummaryRecord = {
  completed: true, ticks: 600, duration_s: 20, cones_hit: 1, sets_entered: 1, off_road_ticks: 0,
  speed_min_mps: 0, speed_max_mps: 11, peak_wheel_angle_rad: 0.3, peak_lateral_accel_mps2: 3, metrics: {},
};
const cone: FailReason = { kind: 'cone_touched', cone: 3, set: 0, time_s: 7.25, x_m: 30.06, y_m: -1.04, text: 'touched cone 4 (obstacle) at x = 30.1 m' };
const area: FailReason = { kind: 'set_entered', set: 0, time_s: 7.1, x_m: 29.5, y_m: -0.9, text: 'entered the area of obstacle at x = 29.5 m' };

describe('verdict words', () => {
  it('a pass, a fail, and a run recorded before verdicts', () => {
    const pass = { ...base, verdict: { passed: true, completed: true, reasons: [], omitted: 0 }, score: 88 };
    const fail = { ...base, verdict: { passed: false, completed: true, reasons: [area, cone], omitted: 0 }, score: 30 };
    expect([verdictWord(pass), verdictTitle(pass), scoreText(pass)]).toEqual(['pass', 'PASS', '88']);
    expect([verdictWord(fail), verdictTitle(fail), scoreText(fail)]).toEqual(['fail', 'FAIL', '30']);
    expect([verdictWord(base), verdictTitle(base), scoreText(base)]).toEqual([null, 'not judged', MISSING]);
    expect([verdictWord(null), scoreText(undefined)]).toEqual([null, MISSING]);
  });
  it('a score of 0 is a score', () => {
    expect(scoreText({ ...base, score: 0 })).toBe('0');
  });
});

describe('fail reasons', () => {
  it('gives each its time, then the server\'s words', () => {
    expect(reasonLine(cone)).toBe('7.3 s — touched cone 4 (obstacle) at x = 30.1 m');
    expect(reasonPlace(cone)).toBe('at 7.3 s, x 30.1 m, y -1.0 m');
  });
  it('counts the reasons the server left out', () => {
    expect(reasonLines({ passed: false, completed: false, reasons: [area], omitted: 2 })).toEqual([
      '7.1 s — entered the area of obstacle at x = 29.5 m',
      '… and 2 more reasons',
    ]);
    expect(reasonLines({ passed: false, completed: false, reasons: [], omitted: 1 })).toEqual(['… and 1 more reason']);
    expect(reasonLines({ passed: true, completed: true, reasons: [] })).toEqual([]);
  });
});

describe('assistance', () => {
  it('hands-off seconds and the work share in percent', () => {
    const a = { hands_off_s: 12.34, guidance_work_share: 0.716, assisted: true };
    expect(assistanceRows(a)).toEqual([
      ['hands off', '12.3 s'],
      ['guidance share of the steering work', '72 %'],
      ['assisted', 'yes'],
    ]);
    expect(assistanceBrief(a)).toBe('12.3 s hands off · 72 % guidance');
    expect(assistanceBrief(null)).toBe(MISSING);
    expect(isAssisted({ ...base, assistance: a })).toBe(true);
    expect(isAssisted({ ...base, assistance: { ...a, assisted: false } })).toBe(false);
  });
  it('old recordings have none', () => {
    expect(assistanceRows(undefined).map(([, v]) => v)).toEqual([MISSING, MISSING, MISSING]);
    expect(isAssisted(base)).toBe(false);
    expect(percent(NaN)).toBe(MISSING);
    expect(percent(0.5, 1)).toBe('50.0 %');
  });
});
