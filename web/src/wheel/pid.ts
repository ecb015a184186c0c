//! USB HID PID class ("Device Class Definition for Physical Interface
//! Devices" 1.0, usage page 0x0F): the standard that DirectInput
//! force-feedback wheels implement. One constant-force effect, built from
//! the device's own report layouts (`descriptor.ts`), so any field sizes,
//! report ids and logical ranges work:
//!
//! 1. Device Control (0x96): Reset, Stop All Effects, Enable Actuators; Device Gain (0x7D) full.
//! 2. Create New Effect (feature 0xAB) with Effect Type = ET Constant Force (0x26).
//! 3. PID Block Load (feature 0x89, read back): the Effect Block Index, and the status (0x8C success).
//! 4. Set Effect (0x21): that block, constant force, Duration all ones (infinite), gain full,
//!    Trigger Button null, Axes Enable X, Direction Enable, Direction 90°.
//! 5. Set Constant Force (0x73) magnitude 0, then Effect Operation (0x77) Start, loop count 1.
//! 6. From then on each force is one Set Constant Force report.
//!
//! Sign: DirectInput's direction is where the force comes from, so with the
//! direction at 90° (east) a positive magnitude pushes towards −X, which is
//! left (the HID X axis grows to the right): positive magnitude = positive
//! (left) torque. Firmwares that read it the other way are handled by the
//! device's `invert` setting (docs/wheels.md).
//!
//! Rotation range: the PID class has no report for it (the range lives in
//! each vendor's configuration tool), so the axis is mapped with the range
//! the user enters, like the wheel's own setting.
//!
//! Pure: builds and parses report bytes; `device.ts` sends them.

import { findField, findReport, findSelector, outReport, readField, ReportWriter, usage, type Field, type OutReport, type ReportLayout } from './descriptor';

export const PID_PAGE = 0x0f;
const P = (id: number): number => usage(PID_PAGE, id);

/** PID usages this module uses (PID 1.0, §5 usage table). */
export const PID = {
  setEffectReport: P(0x21),
  effectBlockIndex: P(0x22),
  effectType: P(0x25),
  etConstantForce: P(0x26),
  duration: P(0x50),
  samplePeriod: P(0x51),
  gain: P(0x52),
  triggerButton: P(0x53),
  triggerRepeatInterval: P(0x54),
  axesEnable: P(0x55),
  directionEnable: P(0x56),
  direction: P(0x57),
  magnitude: P(0x70),
  setConstantForceReport: P(0x73),
  effectOperationReport: P(0x77),
  effectOperation: P(0x78),
  opEffectStart: P(0x79),
  opEffectStop: P(0x7b),
  loopCount: P(0x7c),
  deviceGainReport: P(0x7d),
  deviceGain: P(0x7e),
  blockLoadReport: P(0x89),
  blockLoadStatus: P(0x8b),
  blockLoadSuccess: P(0x8c),
  blockLoadFull: P(0x8d),
  blockLoadError: P(0x8e),
  deviceControlReport: P(0x95),
  deviceControl: P(0x96),
  dcEnableActuators: P(0x97),
  dcDisableActuators: P(0x98),
  dcStopAllEffects: P(0x99),
  dcDeviceReset: P(0x9a),
  startDelay: P(0xa7),
  createNewEffectReport: P(0xab),
} as const;

/** Generic Desktop X (the steering axis) and Y; Ordinal 1 (the first direction / offset instance). */
export const GD_X = usage(0x01, 0x30);
export const GD_Y = usage(0x01, 0x31);
export const ORDINAL_1 = usage(0x0a, 0x01);

/** The effect's direction, degrees: east, so a positive magnitude pushes towards −X (left); see the module doc. */
export const DIRECTION_DEG = 90;
/** Effect Operation's loop count (the duration is infinite, so once is for ever). */
export const LOOP_COUNT = 1;

/** The PID reports of one device. */
export interface PidReports {
  setEffect: ReportLayout;
  setConstantForce: ReportLayout;
  effectOperation: ReportLayout;
  deviceControl: ReportLayout;
  createNewEffect: ReportLayout;
  blockLoad: ReportLayout;
  /** Optional in the spec. */
  deviceGain: ReportLayout | null;
  /** The steering axis (Generic Desktop X in an input report). */
  axis: { reportId: number; field: Field };
}

/** The device's PID reports, or why it cannot do constant force. */
export function pidReports(layouts: ReportLayout[]): PidReports | string {
  const out = (u: number) => findReport(layouts, ['output', 'feature'], u);
  const feat = (u: number) => findReport(layouts, ['feature', 'output'], u);
  const setEffect = out(PID.setEffectReport);
  const setConstantForce = out(PID.setConstantForceReport);
  const effectOperation = out(PID.effectOperationReport);
  const deviceControl = out(PID.deviceControl) ?? out(PID.deviceControlReport);
  const createNewEffect = feat(PID.createNewEffectReport);
  const blockLoad = findReport(layouts, ['feature'], PID.blockLoadReport);
  const missing = Object.entries({ setEffect, setConstantForce, effectOperation, deviceControl, createNewEffect, blockLoad })
    .filter(([, v]) => !v)
    .map(([k]) => k);
  if (!setEffect || !setConstantForce || !effectOperation || !deviceControl || !createNewEffect || !blockLoad)
    return `the device's PID descriptor lacks the ${missing.join(', ')} report${missing.length > 1 ? 's' : ''}`;
  if (!findSelector(createNewEffect, PID.etConstantForce)) return 'the device has no constant-force effect (ET Constant Force, 0x26)';
  const magnitude = findField(setConstantForce, PID.magnitude);
  if (!magnitude) return 'the Set Constant Force report has no Magnitude field';
  if (magnitude.logicalMinimum >= 0) return 'the Set Constant Force magnitude is unsigned (a direction-only sign is not supported)';
  let axis: PidReports['axis'] | null = null;
  for (const l of layouts) {
    const f = l.kind === 'input' ? findField(l, GD_X) : undefined;
    if (f) {
      axis = { reportId: l.reportId, field: f };
      break;
    }
  }
  if (!axis) return 'the device reports no steering axis (Generic Desktop X)';
  return { setEffect, setConstantForce, effectOperation, deviceControl, createNewEffect, blockLoad, deviceGain: out(PID.deviceGainReport) ?? null, axis };
}

export type DeviceCommand = 'reset' | 'stop_all' | 'enable_actuators' | 'disable_actuators';

const CONTROL_USAGE: Record<DeviceCommand, number> = {
  reset: PID.dcDeviceReset,
  stop_all: PID.dcStopAllEffects,
  enable_actuators: PID.dcEnableActuators,
  disable_actuators: PID.dcDisableActuators,
};

/** Device Control (0x96): one command (an array index or a bitmask bit, whichever the device declares). */
export function deviceControl(r: PidReports, command: DeviceCommand): OutReport {
  return outReport(new ReportWriter(r.deviceControl).select(CONTROL_USAGE[command]), `device control: ${command}`);
}

/** Device Gain (0x7D) at `fraction` of its range (we scale forces ourselves: full). */
export function deviceGain(r: PidReports, fraction = 1): OutReport | null {
  if (!r.deviceGain) return null;
  const f = findField(r.deviceGain, PID.deviceGain);
  if (!f) return null;
  return outReport(new ReportWriter(r.deviceGain).set(PID.deviceGain, f.logicalMinimum + fraction * (f.logicalMaximum - f.logicalMinimum)), 'device gain');
}

/** The reports before an effect is created: reset, stop all, actuators on, full gain. */
export function initReports(r: PidReports): OutReport[] {
  const gain = deviceGain(r);
  return [deviceControl(r, 'reset'), deviceControl(r, 'stop_all'), deviceControl(r, 'enable_actuators'), ...(gain ? [gain] : [])];
}

/** Create New Effect (feature 0xAB): a constant force. */
export function createNewEffect(r: PidReports): OutReport {
  return outReport(new ReportWriter(r.createNewEffect).select(PID.etConstantForce, PID.effectType), 'create new effect: constant force');
}

export type BlockLoadStatus = 'success' | 'full' | 'error' | 'unknown';

/**
 * PID Block Load (feature 0x89) as read back: the new effect's block index
 * and the load status. Accepts the data with or without the report id byte
 * in front (Chromium includes it for devices with report ids).
 */
export function parseBlockLoad(r: PidReports, data: DataView): { block: number; status: BlockLoadStatus } {
  const l = r.blockLoad;
  const skip = l.reportId !== 0 && data.byteLength === l.byteLength + 1 && data.getUint8(0) === l.reportId ? 1 : 0;
  const body = new DataView(data.buffer, data.byteOffset + skip, data.byteLength - skip);
  const blockField = findField(l, PID.effectBlockIndex);
  const statusField = findSelector(l, PID.blockLoadSuccess, PID.blockLoadStatus) ?? findSelector(l, PID.blockLoadSuccess);
  const block = blockField ? readField(body, blockField) : NaN;
  let status: BlockLoadStatus = 'unknown';
  if (statusField?.kind === 'array') {
    const v = readField(body, statusField);
    const chosen = statusField.selectors[v - statusField.logicalMinimum];
    status = chosen === PID.blockLoadSuccess ? 'success' : chosen === PID.blockLoadFull ? 'full' : chosen === PID.blockLoadError ? 'error' : 'unknown';
  } else if (statusField) {
    status = readField(body, statusField) === 1 ? 'success' : 'unknown';
  }
  return { block: Number.isFinite(block) ? block : 0, status };
}

/** Set Effect (0x21) for the constant force in `block`: infinite, full gain, no trigger, on X, direction 90°. */
export function setEffect(r: PidReports, block: number): OutReport {
  const l = r.setEffect;
  const w = new ReportWriter(l).set(PID.effectBlockIndex, block).select(PID.etConstantForce, PID.effectType).setAllOnes(PID.duration);
  w.set(PID.triggerRepeatInterval, 0).set(PID.samplePeriod, 0).set(PID.startDelay, 0);
  const gain = findField(l, PID.gain);
  if (gain) w.set(PID.gain, gain.logicalMaximum);
  // Trigger Button "null" (no trigger): all ones, outside the button range.
  w.setAllOnes(PID.triggerButton);
  w.set(GD_X, 1, PID.axesEnable).set(GD_Y, 0, PID.axesEnable).set(PID.directionEnable, 1);
  const dir = findField(l, ORDINAL_1, PID.direction);
  if (dir) w.set(ORDINAL_1, dir.logicalMinimum + Math.round(((dir.logicalMaximum - dir.logicalMinimum) * DIRECTION_DEG) / 360), PID.direction);
  return outReport(w, 'set effect');
}

/** Set Constant Force (0x73): `force` in [−1, 1] of the magnitude's range, positive = left. */
export function setConstantForce(r: PidReports, block: number, force: number): OutReport {
  return outReport(new ReportWriter(r.setConstantForce).set(PID.effectBlockIndex, block).setFraction(PID.magnitude, force), 'set constant force');
}

/** Effect Operation (0x77): start (loop count `LOOP_COUNT`) or stop the effect in `block`. */
export function effectOperation(r: PidReports, block: number, op: 'start' | 'stop'): OutReport {
  const w = new ReportWriter(r.effectOperation).set(PID.effectBlockIndex, block).select(op === 'start' ? PID.opEffectStart : PID.opEffectStop, PID.effectOperation);
  if (op === 'start') w.set(PID.loopCount, LOOP_COUNT);
  return outReport(w, `effect operation: ${op}`);
}

/** The reports that start the effect once its block is known. */
export function startReports(r: PidReports, block: number): OutReport[] {
  return [setEffect(r, block), setConstantForce(r, block, 0), effectOperation(r, block, 'start')];
}

/** The reports that leave the wheel limp: zero force, effect stopped, all effects stopped. */
export function stopReports(r: PidReports, block: number): OutReport[] {
  return [setConstantForce(r, block, 0), effectOperation(r, block, 'stop'), deviceControl(r, 'stop_all')];
}
