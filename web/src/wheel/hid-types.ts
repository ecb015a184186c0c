//! The part of WebHID (https://wicg.github.io/webhid/) this app uses, typed
//! by hand: TypeScript's DOM lib has no WebHID, and these few interfaces
//! keep the wheel code free of a global type package (`@types/w3c-web-hid`
//! would also do; it augments `Navigator` for every module). Only what the
//! wheel code reads or calls is here; structural, so the tests' fake devices
//! satisfy it without the browser.

/** One main item of a report (Input, Output or Feature), as the browser parsed it. */
export interface HIDReportItem {
  isAbsolute?: boolean;
  isArray?: boolean;
  isConstant?: boolean;
  isRange?: boolean;
  hasNull?: boolean;
  /** 32-bit extended usages (page << 16 | id), in order. */
  usages?: number[];
  /** Extended usage range (with `isRange`). */
  usageMinimum?: number;
  usageMaximum?: number;
  /** Bits per field. */
  reportSize?: number;
  /** Fields in this item. */
  reportCount?: number;
  logicalMinimum?: number;
  logicalMaximum?: number;
  unitExponent?: number;
}

/** One report of a collection: its id (0 = the device uses none) and its items in order. */
export interface HIDReportInfo {
  reportId?: number;
  items?: HIDReportItem[];
}

/**
 * A collection. Chromium lists every report item of a collection's
 * descendants in the collection's own reports too, in descriptor order, so
 * a top-level collection's reports are complete and their children's are
 * sub-runs of them (services/device/public/cpp/hid/hid_collection.cc).
 */
export interface HIDCollectionInfo {
  usagePage?: number;
  usage?: number;
  /** 0 physical, 1 application, 2 logical, … */
  type?: number;
  children?: HIDCollectionInfo[];
  inputReports?: HIDReportInfo[];
  outputReports?: HIDReportInfo[];
  featureReports?: HIDReportInfo[];
}

/** An input report: `data` excludes the report id. */
export interface HIDInputReportEvent {
  readonly reportId: number;
  readonly data: DataView;
  /** Event time, ms on the `performance.now()` clock (0 or absent in fakes that do not set it). */
  readonly timeStamp?: number;
}

export interface HIDDevice {
  readonly opened: boolean;
  readonly vendorId: number;
  readonly productId: number;
  readonly productName: string;
  readonly collections: HIDCollectionInfo[];
  open(): Promise<void>;
  close(): Promise<void>;
  sendReport(reportId: number, data: BufferSource): Promise<void>;
  sendFeatureReport(reportId: number, data: BufferSource): Promise<void>;
  /** The report; Chromium puts the report id first when the device uses ids (`pid.ts` accepts both). */
  receiveFeatureReport(reportId: number): Promise<DataView>;
  addEventListener(type: 'inputreport', listener: (ev: HIDInputReportEvent) => void): void;
  removeEventListener(type: 'inputreport', listener: (ev: HIDInputReportEvent) => void): void;
}

export interface HIDDeviceFilter {
  vendorId?: number;
  productId?: number;
  usagePage?: number;
  usage?: number;
}

export interface HIDConnectionEvent {
  readonly device: HIDDevice;
}

export interface HID {
  requestDevice(options: { filters: HIDDeviceFilter[] }): Promise<HIDDevice[]>;
  getDevices(): Promise<HIDDevice[]>;
  addEventListener(type: 'connect' | 'disconnect', listener: (ev: HIDConnectionEvent) => void): void;
  removeEventListener(type: 'connect' | 'disconnect', listener: (ev: HIDConnectionEvent) => void): void;
}

/** `navigator.hid`, or null where the browser has no WebHID (Firefox, Safari) or the page is not a secure context. */
export function webHid(): HID | null {
  const hid = (globalThis.navigator as unknown as { hid?: HID } | undefined)?.hid;
  return hid ?? null;
}
