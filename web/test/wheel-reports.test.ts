import { describe, expect, it } from 'vitest';
import { fieldsOf, findField, layoutReports, readField, ReportWriter, usage, writeField, type ReportLayout } from '../src/wheel/descriptor';
import * as lg from '../src/wheel/lg4ff';
import * as pid from '../src/wheel/pid';
import { classify } from '../src/wheel/device';
import { createBody } from '../src/views/drive/setup';
import { collections, g29Steps, G29, PID_IDS, pidWheelSteps, PID_WHEEL } from './fixtures/hid-descriptors.mjs';

const hex = (b: Uint8Array) => Array.from(b, (x) => x.toString(16).padStart(2, '0')).join(' ');
const bytes = (s: string) => new Uint8Array(s.split(' ').map((x) => parseInt(x, 16)));

const pidLayouts = (opts = {}) => layoutReports(collections(pidWheelSteps(opts)));
const pidOf = (opts = {}) => {
  const r = pid.pidReports(pidLayouts(opts));
  if (typeof r === 'string') throw new Error(r);
  return r;
};
const layout = (ls: ReportLayout[], kind: string, id: number) => {
  const l = ls.find((x) => x.kind === kind && x.reportId === id);
  if (!l) throw new Error(`no ${kind} report ${id}`);
  return l;
};

describe('report layouts from WebHID collections', () => {
  it('lays fields out in item order, reportSize × reportCount bits each, LSB first', () => {
    const set = layout(pidLayouts(), 'output', PID_IDS.setEffect);
    const at = (u: number, within?: number) => {
      const f = findField(set, u, within);
      return f && [f.bitOffset, f.bitSize];
    };
    expect(at(pid.PID.effectBlockIndex)).toEqual([0, 8]);
    expect(at(pid.PID.duration)).toEqual([16, 16]);
    expect(at(pid.PID.triggerRepeatInterval)).toEqual([32, 16]);
    expect(at(pid.PID.samplePeriod)).toEqual([48, 16]);
    expect(at(pid.PID.startDelay)).toEqual([64, 16]);
    expect(at(pid.PID.gain)).toEqual([80, 8]);
    expect(at(pid.PID.triggerButton)).toEqual([88, 8]);
    expect(at(pid.GD_X, pid.PID.axesEnable)).toEqual([96, 1]);
    expect(at(pid.GD_Y, pid.PID.axesEnable)).toEqual([97, 1]);
    expect(at(pid.PID.directionEnable)).toEqual([98, 1]);
    // The same usage (Ordinal 1) in two collections of one report: told apart by the collection.
    expect(at(pid.ORDINAL_1, pid.PID.direction)).toEqual([104, 16]);
    expect(at(pid.ORDINAL_1, usage(0x0f, 0x58))).toEqual([120, 16]);
    expect(set.byteLength).toBe(17);
  });

  it('packs a field that straddles bytes, signed, and clamps to what its bits hold', () => {
    const { fields, bitLength } = fieldsOf([
      { usages: [usage(1, 0x39)], reportSize: 3, reportCount: 1, logicalMinimum: 0, logicalMaximum: 7 },
      { usages: [usage(1, 0x30)], reportSize: 12, reportCount: 1, logicalMinimum: -2048, logicalMaximum: 2047 },
      { isConstant: true, reportSize: 1, reportCount: 1 },
    ]);
    expect(bitLength).toBe(16);
    const [hat, x] = fields as [NonNullable<(typeof fields)[0]>, NonNullable<(typeof fields)[0]>];
    expect([x.bitOffset, x.bitSize, x.signed]).toEqual([3, 12, true]);
    const b = new Uint8Array(2);
    writeField(b, hat, 5);
    writeField(b, x, -5);
    // -5 in 12 bits = 0xffb, shifted left 3 over the hat's 0b101: 0x7fdd, LSB first.
    expect(hex(b)).toBe('dd 7f');
    expect(readField(b, hat)).toBe(5);
    expect(readField(b, x)).toBe(-5);
    writeField(b, x, 5000);
    expect(readField(b, x)).toBe(2047);
    writeField(b, x, -5000);
    expect(readField(b, x)).toBe(-2048);
    expect(readField(b, hat)).toBe(5);
  });

  it('writes a signed 16-bit magnitude little-endian, and reads the G29 axis at byte 4', () => {
    const w = new ReportWriter(layout(pidLayouts(), 'output', PID_IDS.setConstant)).set(pid.PID.magnitude, -10000);
    expect(hex(w.data)).toBe('00 f0 d8');
    const g29 = layoutReports(collections(g29Steps()));
    const input = layout(g29, 'input', 0);
    const xf = findField(input, pid.GD_X);
    expect([xf?.bitOffset, xf?.bitSize, xf?.logicalMaximum]).toEqual([32, 16, 65535]);
    const report = bytes('08 00 00 00 34 12 ff ff ff 00 00 00');
    expect(readField(report, xf!)).toBe(0x1234);
  });

  it('expands usage ranges and selects array usages by index', () => {
    const ls = pidLayouts();
    const input = layout(ls, 'input', PID_IDS.input);
    expect(findField(input, usage(9, 8))?.bitOffset).toBe(7);
    const w = new ReportWriter(layout(ls, 'feature', PID_IDS.createNewEffect)).select(pid.PID.etConstantForce, pid.PID.effectType);
    expect(hex(w.data)).toBe('01 00 00');
    expect(w.missing).toEqual([]);
    w.set(usage(0x0f, 0x99), 1);
    expect(w.missing).toEqual([usage(0x0f, 0x99)]);
  });
});

// Expected bytes written by hand from drivers/hid/hid-lg4ff.c, the function named on each.
describe('Logitech classic reports, byte for byte', () => {
  const g29 = lg.lg4ffModel(0x046d, 0xc24f)!;
  const dfp = lg.lg4ffModel(0x046d, 0xc298)!;
  it('constant force in slot 1 (lg4ff_play: 11 08 x 80 00 00 00, x = 0x80 + level; 0x80 → stop 13 …)', () => {
    expect(hex(lg.constantForce(1))).toBe('11 08 ff 80 00 00 00');
    expect(hex(lg.constantForce(-1))).toBe('11 08 01 80 00 00 00');
    expect(hex(lg.constantForce(0.5))).toBe('11 08 c0 80 00 00 00');
    expect(hex(lg.constantForce(-0.25))).toBe('11 08 60 80 00 00 00');
    expect(hex(lg.constantForce(0))).toBe('13 00 00 00 00 00 00');
    expect(hex(lg.constantForce(NaN))).toBe('13 00 00 00 00 00 00');
    expect(hex(lg.constantForce(7))).toBe('11 08 ff 80 00 00 00');
    expect(hex(lg.stopForce())).toBe('13 00 00 00 00 00 00');
  });
  it('autocentre off (lg4ff_set_autocenter_default, magnitude 0: f5 00 …)', () => {
    expect(hex(lg.autocenterOff())).toBe('f5 00 00 00 00 00 00');
  });
  it('G25/G27/DFGT/G29 range (lg4ff_set_range_g25: f8 81 lo hi 00 00 00)', () => {
    expect(lg.setRange(g29, 900).map(hex)).toEqual(['f8 81 84 03 00 00 00']);
    expect(lg.setRange(g29, 540).map(hex)).toEqual(['f8 81 1c 02 00 00 00']);
    expect(lg.setRange(g29, 270).map(hex)).toEqual(['f8 81 0e 01 00 00 00']);
    expect(lg.setRange(g29, 2000).map(hex)).toEqual(['f8 81 84 03 00 00 00']);
    expect(lg.setRange(g29, 10).map(hex)).toEqual(['f8 81 28 00 00 00 00']);
  });
  it('DFP range (lg4ff_set_range_dfp: coarse f8 03 / f8 02, then the fine limit 81 0b …)', () => {
    expect(lg.setRange(dfp, 900).map(hex)).toEqual(['f8 03 00 00 00 00 00', '81 0b 00 00 00 00 00']);
    expect(lg.setRange(dfp, 200).map(hex)).toEqual(['f8 02 00 00 00 00 00', '81 0b 00 00 00 00 00']);
    // 540°: start_left = (900−540+1)·2047/900 = 821 (0x335), start_right = 0xfff − 821 = 0xcca:
    // 0x335>>4 = 0x33, 0xcca>>4 = 0xcc, (0xa<<4)|0x4 = 0xa4.
    expect(lg.setRange(dfp, 540).map(hex)).toEqual(['f8 03 00 00 00 00 00', '81 0b 33 cc ff a4 ff']);
    // 180°: start_left = (200−180+1)·2047/200 = 214 (0xd6), start_right = 0xf29: 0x0d, 0xf2, (0x8<<4)|0x6 = 0x86.
    expect(lg.setRange(dfp, 180).map(hex)).toEqual(['f8 02 00 00 00 00 00', '81 0b 0d f2 ff 86 ff']);
  });
  it('takes over with autocentre off then the range', () => {
    expect(lg.initReports(g29, 900).map(hex)).toEqual(['f5 00 00 00 00 00 00', 'f8 81 84 03 00 00 00']);
  });
  it('native-mode switches (lg4ff_mode_switch_ext09_g29/_g27/_dfgt, _ext16_g25, _ext01_dfp)', () => {
    const m = (id: number) => lg.nativeModeSwitch(lg.lg4ffModel(0x046d, id)!).map(hex);
    expect(m(0xc24f)).toEqual(['f8 0a 00 00 00 00 00', 'f8 09 05 01 01 00 00']);
    expect(m(0xc29b)).toEqual(['f8 0a 00 00 00 00 00', 'f8 09 04 01 00 00 00']);
    expect(m(0xc29a)).toEqual(['f8 0a 00 00 00 00 00', 'f8 09 03 01 00 00 00']);
    expect(m(0xc299)).toEqual(['f8 10 00 00 00 00 00']);
    expect(m(0xc298)).toEqual(['f8 01 00 00 00 00 00']);
  });
  it('the axis spans the set range, or the DFP’s coarse range (lg4ff_adjust_dfp_x_axis)', () => {
    expect(lg.axisSpanDeg(g29, 540)).toBe(540);
    expect(lg.axisSpanDeg(dfp, 540)).toBe(900);
    expect(lg.axisSpanDeg(dfp, 180)).toBe(200);
  });
});

describe('HID PID reports, byte for byte against the PID 1.0 layout of the test wheel', () => {
  it('finds every report and the axis', () => {
    const r = pidOf();
    expect([r.setEffect.reportId, r.setConstantForce.reportId, r.effectOperation.reportId, r.deviceControl.reportId, r.createNewEffect.reportId, r.blockLoad.reportId, r.deviceGain?.reportId]).toEqual([
      PID_IDS.setEffect, PID_IDS.setConstant, PID_IDS.effectOperation, PID_IDS.deviceControl, PID_IDS.createNewEffect, PID_IDS.blockLoad, PID_IDS.deviceGain,
    ]);
    expect([r.axis.reportId, r.axis.field.bitOffset, r.axis.field.bitSize, r.axis.field.signed]).toEqual([PID_IDS.input, 8, 16, true]);
    expect([r.createNewEffect.kind, r.blockLoad.kind, r.setEffect.kind]).toEqual(['feature', 'feature', 'output']);
  });
  it('device control as an array (index from 1) and as a bitmask', () => {
    const r = pidOf();
    expect(pid.initReports(r).map((o) => `${o.kind} ${o.reportId.toString(16)}: ${hex(o.data)}`)).toEqual(['output 1c: 04', 'output 1c: 03', 'output 1c: 01', 'output 1d: ff']);
    const b = pidOf({ deviceControlBitmask: true });
    expect([hex(pid.deviceControl(b, 'reset').data), hex(pid.deviceControl(b, 'stop_all').data), hex(pid.deviceControl(b, 'enable_actuators').data)]).toEqual(['08', '04', '01']);
  });
  it('create new effect: ET Constant Force, byte count 0', () => {
    const o = pid.createNewEffect(pidOf());
    expect([o.kind, o.reportId, hex(o.data)]).toEqual(['feature', PID_IDS.createNewEffect, '01 00 00']);
  });
  it('block load read back, with or without the report id in front', () => {
    const r = pidOf();
    expect(pid.parseBlockLoad(r, new DataView(bytes('22 05 01 10 00').buffer))).toEqual({ block: 5, status: 'success' });
    expect(pid.parseBlockLoad(r, new DataView(bytes('05 01 10 00').buffer))).toEqual({ block: 5, status: 'success' });
    expect(pid.parseBlockLoad(r, new DataView(bytes('22 00 02 00 00').buffer)).status).toBe('full');
    expect(pid.parseBlockLoad(r, new DataView(bytes('22 00 03 00 00').buffer)).status).toBe('error');
  });
  it('set effect: block, constant, infinite, full gain, no trigger, X, direction 90° (9000 of 36000)', () => {
    const o = pid.setEffect(pidOf(), 5);
    // 05 | 01 | ffff 0000 0000 0000 | ff | ff (null button) | 0b101 (X, no Y, direction enable) | 2823 | 0000
    expect([o.kind, o.reportId, hex(o.data)]).toEqual(['output', PID_IDS.setEffect, '05 01 ff ff 00 00 00 00 00 00 ff ff 05 28 23 00 00']);
  });
  it('set constant force: magnitude scaled to ±10000, positive = left', () => {
    const r = pidOf();
    expect(hex(pid.setConstantForce(r, 5, 0.5).data)).toBe('05 88 13');
    expect(hex(pid.setConstantForce(r, 5, -1).data)).toBe('05 f0 d8');
    expect(hex(pid.setConstantForce(r, 5, 0).data)).toBe('05 00 00');
    expect(hex(pid.setConstantForce(r, 5, NaN).data)).toBe('05 00 00');
  });
  it('effect operation: start with loop count 1, stop', () => {
    const r = pidOf();
    expect(hex(pid.effectOperation(r, 5, 'start').data)).toBe('05 01 01');
    expect(hex(pid.effectOperation(r, 5, 'stop').data)).toBe('05 03 00');
    expect(pid.startReports(r, 5).map((o) => o.what)).toEqual(['set effect', 'set constant force', 'effect operation: start']);
    expect(pid.stopReports(r, 5).map((o) => hex(o.data))).toEqual(['05 00 00', '05 03 00', '03']);
  });
  it('refuses a PID device that cannot load an effect', () => {
    const steps = pidWheelSteps();
    const at = steps.findIndex((s: { open?: number[] }) => s.open?.[1] === 0x89);
    const noBlockLoad = steps.slice(0, at).concat(steps.slice(-1));
    expect(pid.pidReports(layoutReports(collections(noBlockLoad)))).toMatch(/blockLoad/);
  });
});

describe('choosing the protocol', () => {
  it('Logitech by id, PID by usage page 0x0F, else a reason', () => {
    expect(classify({ ...G29, collections: collections(g29Steps()) })).toMatchObject({ kind: 'lg4ff', model: { name: 'Logitech G29' } });
    expect(classify({ ...PID_WHEEL, collections: collections(pidWheelSteps()) })).toEqual({ kind: 'pid' });
    expect(classify({ vendorId: 0x046d, productId: 0xc294, collections: [] })).toMatchObject({ kind: 'refused', compatibilityMode: true });
    const pad = classify({ vendorId: 0x045e, productId: 0x028e, collections: collections(g29Steps()) });
    expect(pad.kind).toBe('refused');
    expect(pad.kind === 'refused' && pad.why).toMatch(/0x0F/);
  });
});

describe('the session body', () => {
  it('asks for a physical wheel only when one is chosen', () => {
    const base = { trainee: 'ana', course: 'slalom', guidance: 'fixed', speed: 'pedals', kmh: 40, seed: 3, expert: 'd1' } as const;
    expect(createBody({ ...base, wheel: 'physical' })).toMatchObject({ wheel: 'physical', guidance: { mode: 'fixed', authority: 1 } });
    expect(createBody({ ...base, wheel: 'simulated' })).not.toHaveProperty('wheel');
    expect(createBody(base)).not.toHaveProperty('wheel');
  });
});
