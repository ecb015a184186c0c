import { describe, expect, it } from 'vitest';
import type { NextStep } from '../src/api/types';
import { guidanceLabel, meanCiText, nextStepText, opensAt, runCount, speedLabel, STARTER_PROGRAM, stepText, testText } from '../src/lib/programs';
import { ciRange } from '../src/plots/ci';

const next: NextStep = {
  step: 0, label: 'baseline 1', kind: 'baseline', run: 0, runs: 2, course: 'slalom',
  speed: { kind: 'constant', kmh: 40 }, guidance: { mode: 'off' }, available_at: null,
};

describe('program steps in words', () => {
  it('says the next step as the drive page offers it', () => {
    expect(nextStepText('Slalom basics', next)).toBe('Program Slalom basics — baseline 1, run 1 of 2: slalom, 40 km/h, guidance off');
    expect(stepText({ ...next, label: 'practice 1', kind: 'training', run: 4, runs: 5, guidance: { mode: 'fading' } })).toBe('practice 1, run 5 of 5: slalom, 40 km/h, fading guidance');
    expect(nextStepText('P', null)).toBe('Program P — complete');
  });
  it('speeds and guidance', () => {
    expect(speedLabel({ kind: 'constant', kmh: 60 })).toBe('60 km/h');
    expect(speedLabel({ kind: 'random' })).toBe('random speed profile');
    expect(speedLabel(undefined)).toBe('default speed');
    expect(guidanceLabel({ mode: 'fixed', authority: 0.5 })).toBe('fixed guidance (authority 0.50)');
    expect(guidanceLabel({ mode: 'fixed', authority: 1 })).toBe('fixed guidance');
    expect(guidanceLabel({})).toBe('fixed guidance');
  });
  it('a retention test opens later, or is open', () => {
    const now = new Date('2026-12-16T12:00:00Z');
    expect(opensAt({ ...next, available_at: '2026-12-17T12:00:00Z' }, now)?.toISOString()).toBe('2026-12-17T12:00:00.000Z');
    expect(opensAt({ ...next, available_at: '2026-12-16T11:00:00Z' }, now)).toBeNull();
    expect(opensAt(next, now)).toBeNull();
  });
  it('the starter program has every kind of step', () => {
    expect(STARTER_PROGRAM.steps.map((s) => s.kind)).toEqual(['baseline', 'training', 'post_test', 'retention']);
    expect(runCount(STARTER_PROGRAM)).toBe(5);
  });
});

describe('test scores and intervals', () => {
  it('a trainee\'s test', () => {
    expect(testText({ runs: 2, pass_rate: 0.5, cones_hit: 2.5, rms_error_deg: 3.14 })).toBe('pass 50 % · 2.5 cones · RMS 3.1°');
    expect(testText({ runs: 1, pass_rate: 0, cones_hit: 4, rms_error_deg: null })).toBe('pass 0 % · 4.0 cones · RMS —');
    expect(testText(null)).toBe('—');
  });
  it('a group mean with its interval, scaled', () => {
    // Pass rates 0, 1, 0.5: mean 0.5, half-width 4.303 · 0.5 / √3 = 1.242.
    const m = { mean: 0.5, lo: 0.5 - 1.2422, hi: 0.5 + 1.2422, n: 3 };
    expect(meanCiText(m, 0, 100, ' %')).toBe('50 % [-74 %, 174 %]');
    expect(meanCiText({ mean: 2, lo: 2, hi: 2, n: 1 }, 1)).toBe('2.0 (one trainee: no interval)');
    expect(meanCiText(null)).toBe('—');
  });
  it('the error-bar axis spans every interval and at least [0, minHi]', () => {
    expect(ciRange([{ label: 'a', ci: { mean: 0.5, lo: -0.7, hi: 1.7, n: 3 } }, { label: 'b', ci: null }])).toEqual([-0.7, 1.7]);
    expect(ciRange([{ label: 'a', ci: { mean: 0.2, lo: 0.1, hi: 0.3, n: 2 } }], 1)).toEqual([0, 1]);
    expect(ciRange([], 5)).toEqual([0, 5]);
  });
});

describe('the editor\'s document', () => {
  it('one line per step, and it parses back to the same program', async () => {
    const { programJson } = await import('../src/lib/programs');
    const p = { name: 'P', description: 'd', steps: [{ kind: 'baseline' as const, runs: 1, courses: ['slalom'], speed: { kind: 'constant' as const, kmh: 40 } }] };
    const text = programJson(p);
    expect(text).toBe('{\n  "name": "P",\n  "description": "d",\n  "steps": [\n    {"kind": "baseline", "runs": 1, "courses": ["slalom"], "speed": {"kind": "constant", "kmh": 40}}\n  ]\n}');
    expect(JSON.parse(text)).toEqual(p);
    expect(JSON.parse(programJson(STARTER_PROGRAM))).toEqual(STARTER_PROGRAM);
    const odd = { name: 'a":b,"c', steps: [{ ...p.steps[0]!, name: 'x":, "y' }] };
    expect(JSON.parse(programJson(odd))).toEqual(odd);
  });
});
