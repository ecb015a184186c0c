//! A force-feedback wheel through WebHID: choose it (a user gesture), pick
//! its protocol (the Logitech classic one by vendor/product id, else HID PID
//! when its descriptor has the PID usage page 0x0F, else refuse with the
//! reason), take it over (range, autocentre off, gain, the constant-force
//! effect), read its steering angle from every input report with the
//! report's time, send forces, and let go.
//!
//! This is the I/O shell around `lg4ff.ts`, `pid.ts` and `descriptor.ts`
//! (pure). It knows nothing of guidance or sessions: `ffb.ts` runs the loop.
//! The connected wheel outlives a page: the app is one document, so the
//! drive page finds the wheel the session form connected (`connectedWheel`).

import { angleFromAxis, sanitizeRange } from './axis';
import { layoutReports, readField, type Field, type OutReport } from './descriptor';
import type { HID, HIDCollectionInfo, HIDDevice, HIDDeviceFilter, HIDInputReportEvent } from './hid-types';
import * as lg from './lg4ff';
import * as pid from './pid';
import { DEFAULT_PID_PEAK_NM } from './safety';

/** Devices offered in the browser's chooser: the Logitech wheels, joysticks, multi-axis controllers and PID devices. */
export const REQUEST_FILTERS: HIDDeviceFilter[] = [
  ...[lg.DRIVING_FORCE_EX_ID, ...lg.LG4FF_MODELS.map((m) => m.productId)].map((productId) => ({ vendorId: lg.LOGITECH_VENDOR_ID, productId })),
  { usagePage: 0x01, usage: 0x04 },
  { usagePage: 0x01, usage: 0x08 },
  { usagePage: pid.PID_PAGE },
];

/** Block Load is read back this many times before the effect counts as refused (the kernel's pidff tries 60 with waits). */
const BLOCK_LOAD_TRIES = 10;

export interface WheelSettings {
  /** Lock-to-lock rotation range, degrees. */
  range_deg: number;
  /** A PID wheel's peak torque, N·m (Logitech models have theirs built in). */
  pid_peak_nm: number;
  /** Reverse a PID wheel's force (for firmwares that read the direction the other way). */
  pid_invert: boolean;
}

export const DEFAULT_SETTINGS: WheelSettings = { range_deg: 900, pid_peak_nm: DEFAULT_PID_PEAK_NM, pid_invert: false };

/** Why a device cannot be driven, in words for the form. */
export class WheelError extends Error {
  constructor(
    message: string,
    /** A multimode Logitech wheel in compatibility mode: switch it with `switchToNativeMode`. */
    readonly compatibilityMode = false,
  ) {
    super(message);
  }
}

type Protocol = { kind: 'lg4ff'; model: lg.Lg4ffModel } | { kind: 'pid'; reports: pid.PidReports; block: number };

function hasPidPage(cs: HIDCollectionInfo[] | undefined): boolean {
  return (cs ?? []).some((c) => c.usagePage === pid.PID_PAGE || hasPidPage(c.children));
}

/** Which protocol a device speaks, before opening it: a Logitech model, PID, or why neither. */
export function classify(dev: Pick<HIDDevice, 'vendorId' | 'productId' | 'collections'>): { kind: 'lg4ff'; model: lg.Lg4ffModel } | { kind: 'pid' } | { kind: 'refused'; why: string; compatibilityMode?: boolean } {
  const model = lg.lg4ffModel(dev.vendorId, dev.productId);
  if (model) return { kind: 'lg4ff', model };
  if (dev.vendorId === lg.LOGITECH_VENDOR_ID && dev.productId === lg.DRIVING_FORCE_EX_ID)
    return {
      kind: 'refused',
      compatibilityMode: true,
      why: 'This Logitech wheel is in Driving Force compatibility mode (product c294): it reports a 200° wheel with no range command. Choose your model below to switch it to its native mode, then connect it again.',
    };
  if (hasPidPage(dev.collections)) return { kind: 'pid' };
  return { kind: 'refused', why: `${hex(dev.vendorId)}:${hex(dev.productId)} is neither a supported Logitech wheel nor a HID PID force-feedback device (its descriptor has no usage page 0x0F), so it cannot be driven.` };
}

const hex = (n: number) => n.toString(16).padStart(4, '0');

/** Asks the user for a wheel (must run in a user gesture); null if they chose none. */
export async function chooseWheel(hid: HID): Promise<HIDDevice | null> {
  const devices = await hid.requestDevice({ filters: REQUEST_FILTERS });
  return devices[0] ?? null;
}

/** A wheel the page was already allowed to use (no gesture needed), the first one that can be driven. */
export async function knownWheel(hid: HID): Promise<HIDDevice | null> {
  const devices = await hid.getDevices();
  return devices.find((d) => classify(d).kind !== 'refused') ?? null;
}

async function send(dev: HIDDevice, r: OutReport): Promise<void> {
  const data = r.data as Uint8Array<ArrayBuffer>;
  if (r.kind === 'feature') await dev.sendFeatureReport(r.reportId, data);
  else await dev.sendReport(r.reportId, data);
}

const lgOut = (data: Uint8Array, what: string): OutReport => ({ kind: 'output', reportId: 0, data, what });

/** Sends a multimode Logitech wheel's native-mode switch; it then leaves and comes back as another device. */
export async function switchToNativeMode(dev: HIDDevice, model: lg.Lg4ffModel): Promise<void> {
  if (!dev.opened) await dev.open();
  for (const r of lg.nativeModeSwitch(model)) await send(dev, lgOut(r, 'native mode switch'));
  await dev.close().catch(() => undefined);
}

/** The steering axis of a device: the descriptor's Generic Desktop X in an input report, else a Logitech model's known place in report 0. */
function steeringAxis(dev: HIDDevice, model: lg.Lg4ffModel | null): { reportId: number; field: Field } | null {
  for (const l of layoutReports(dev.collections)) {
    const f = l.kind === 'input' ? l.fields.find((x) => x.kind === 'variable' && x.usage === pid.GD_X) : undefined;
    if (f) return { reportId: l.reportId, field: f };
  }
  if (!model) return null;
  const { offset, size } = model.axisBits;
  return { reportId: 0, field: { usage: pid.GD_X, selectors: [], kind: 'variable', bitOffset: offset, bitSize: size, logicalMinimum: 0, logicalMaximum: 2 ** size - 1, signed: false, path: [] } };
}

export interface WheelInfo {
  name: string;
  /** 'Logitech classic' or 'HID PID'. */
  protocol: string;
  /** Peak torque the force fraction is scaled by, N·m. */
  peak_nm: number;
  /** The range in force, degrees. */
  range_deg: number;
}

/** One opened wheel. */
export class WheelDevice {
  /** The latest angle, rad (positive = left), and when it was read (ms, `performance.now()` clock). */
  angle_rad = NaN;
  at_ms = NaN;
  /** The range in force, degrees. */
  range_deg: number;
  /** Called on every input report that carries the steering axis. */
  onAngle: ((angle_rad: number, t_ms: number) => void) | null = null;
  private spanDeg: number;
  private readonly listener = (ev: HIDInputReportEvent) => this.onReport(ev);

  private constructor(
    readonly dev: HIDDevice,
    private readonly protocol: Protocol,
    private readonly axis: { reportId: number; field: Field },
    private settings: WheelSettings,
    rangeDeg: number,
  ) {
    this.spanDeg = protocol.kind === 'lg4ff' ? lg.axisSpanDeg(protocol.model, rangeDeg) : rangeDeg;
    this.range_deg = rangeDeg;
    dev.addEventListener('inputreport', this.listener);
  }

  get info(): WheelInfo {
    const p = this.protocol;
    return {
      name: p.kind === 'lg4ff' ? p.model.name : this.dev.productName || 'HID PID wheel',
      protocol: p.kind === 'lg4ff' ? 'Logitech classic' : 'HID PID',
      peak_nm: p.kind === 'lg4ff' ? p.model.peakNm : this.settings.pid_peak_nm,
      range_deg: this.range_deg,
    };
  }

  /** Opens and takes over `dev`: throws a `WheelError` saying why it cannot be driven. */
  static async open(dev: HIDDevice, settings: WheelSettings): Promise<WheelDevice> {
    const c = classify(dev);
    if (c.kind === 'refused') throw new WheelError(c.why, c.compatibilityMode ?? false);
    if (!dev.opened) await dev.open();
    if (c.kind === 'lg4ff') {
      const range = lg.clampRange(c.model, settings.range_deg);
      const axis = steeringAxis(dev, c.model);
      if (!axis) throw new WheelError('the wheel reports no steering axis');
      for (const r of lg.initReports(c.model, range)) await send(dev, lgOut(r, 'init'));
      return new WheelDevice(dev, { kind: 'lg4ff', model: c.model }, axis, settings, range);
    }
    const reports = pid.pidReports(layoutReports(dev.collections));
    if (typeof reports === 'string') throw new WheelError(`This PID device cannot play a constant force: ${reports}.`);
    for (const r of pid.initReports(reports)) await send(dev, r);
    await send(dev, pid.createNewEffect(reports));
    let loaded: { block: number; status: pid.BlockLoadStatus } = { block: 0, status: 'unknown' };
    for (let i = 0; i < BLOCK_LOAD_TRIES && loaded.status !== 'success'; i++) {
      loaded = pid.parseBlockLoad(reports, await dev.receiveFeatureReport(reports.blockLoad.reportId));
      if (loaded.status === 'full' || loaded.status === 'error') break;
    }
    if (loaded.status !== 'success' || !(loaded.block > 0)) throw new WheelError(`The wheel refused the constant-force effect (block load ${loaded.status}).`);
    for (const r of pid.startReports(reports, loaded.block)) await send(dev, r);
    const range = sanitizeRange(settings.range_deg);
    return new WheelDevice(dev, { kind: 'pid', reports, block: loaded.block }, reports.axis, settings, range);
  }

  /** New settings: a PID wheel's direction at once, its peak with the next force loop (the drive page). */
  updateSettings(s: WheelSettings): void {
    this.settings = s;
  }

  /** The report that puts out `force` in [−1, 1] of the peak, positive = left. */
  forceReport(force: number): OutReport {
    const p = this.protocol;
    if (p.kind === 'lg4ff') return lgOut(lg.constantForce(force), 'constant force');
    return pid.setConstantForce(p.reports, p.block, this.settings.pid_invert ? -force : force);
  }

  /** Sends one force report (`LatestSender` keeps these one at a time). */
  sendForce(force: number): Promise<void> {
    return send(this.dev, this.forceReport(force));
  }

  /** Zero force at once, bypassing any queue (page hide, unload): fire and forget. */
  stopNow(): void {
    const p = this.protocol;
    const r = p.kind === 'lg4ff' ? lgOut(lg.stopForce(), 'stop force') : pid.setConstantForce(p.reports, p.block, 0);
    send(this.dev, r).catch(() => undefined);
  }

  /** Changes the rotation range (sent to Logitech wheels; for PID it only changes the mapping). */
  async setRange(rangeDeg: number): Promise<void> {
    const p = this.protocol;
    if (p.kind === 'lg4ff') {
      const range = lg.clampRange(p.model, rangeDeg);
      for (const r of lg.setRange(p.model, range)) await send(this.dev, lgOut(r, 'range'));
      this.range_deg = range;
      this.spanDeg = lg.axisSpanDeg(p.model, range);
    } else {
      this.range_deg = sanitizeRange(rangeDeg);
      this.spanDeg = this.range_deg;
    }
  }

  /** Stops the effect and closes the device. */
  async close(): Promise<void> {
    this.dev.removeEventListener('inputreport', this.listener);
    const p = this.protocol;
    const last = p.kind === 'lg4ff' ? [lgOut(lg.stopForce(), 'stop force')] : pid.stopReports(p.reports, p.block);
    for (const r of last) await send(this.dev, r).catch(() => undefined);
    await this.dev.close().catch(() => undefined);
  }

  private onReport(ev: HIDInputReportEvent): void {
    if (ev.reportId !== this.axis.reportId) return;
    const f = this.axis.field;
    const angle = angleFromAxis(readField(ev.data, f), f.logicalMinimum, f.logicalMaximum, this.spanDeg);
    const t = ev.timeStamp && ev.timeStamp > 0 ? ev.timeStamp : performance.now();
    this.angle_rad = angle;
    this.at_ms = t;
    this.onAngle?.(angle, t);
  }
}

/** The wheel connected in this document (the form connects it, the drive page uses it). */
let current: WheelDevice | null = null;
const listeners = new Set<(w: WheelDevice | null) => void>();

export function connectedWheel(): WheelDevice | null {
  return current;
}

export function setConnectedWheel(w: WheelDevice | null): void {
  current = w;
  for (const l of listeners) l(w);
}

/** Calls `fn` when the connected wheel changes; returns the unsubscribe. */
export function onWheelChange(fn: (w: WheelDevice | null) => void): () => void {
  listeners.add(fn);
  return () => listeners.delete(fn);
}
