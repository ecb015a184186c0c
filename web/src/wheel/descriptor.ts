//! HID report layouts from WebHID's parsed descriptor, and the bit packing
//! of report bytes by usage.
//!
//! WebHID does not expose the raw report descriptor; it exposes
//! `HIDDevice.collections`. Chromium lists every main item of a collection's
//! descendants in that collection's reports too, in descriptor order, so a
//! top-level collection's reports hold the complete item order of each
//! report, and each child collection's items are a contiguous sub-run of
//! its parent's. From the first we lay the fields out (item order,
//! `reportSize × reportCount` bits each, LSB first: HID 1.11 §5.8, §6.2.2);
//! from the second we know which collections (e.g. the PID "Direction"
//! logical collection) enclose each field, which tells apart two fields with
//! the same usage in one report (Ordinal 1 in Direction vs Type Specific
//! Block Offset).
//!
//! Pure: no device, no I/O. Offsets are in the report's data, which excludes
//! the report id byte (WebHID's `sendReport(reportId, data)` adds it).

import type { HIDCollectionInfo, HIDReportInfo, HIDReportItem } from './hid-types';

export type ReportKind = 'input' | 'output' | 'feature';

/** A 32-bit extended usage: page in the high 16 bits. */
export const usage = (page: number, id: number): number => ((page & 0xffff) * 0x10000 + (id & 0xffff)) >>> 0;

/** The highest number of usages a range item may expand to (a bad descriptor must not allocate without bound). */
const MAX_RANGE_USAGES = 1024;

/** One field of a report. */
export interface Field {
  /** A variable field's usage (0 for padding and array fields). */
  usage: number;
  /** An array field's selectable usages: its value `logicalMinimum + i` selects `selectors[i]`. */
  selectors: number[];
  kind: 'variable' | 'array' | 'constant';
  /** Bit offset in the report's data (report id excluded), LSB first. */
  bitOffset: number;
  bitSize: number;
  logicalMinimum: number;
  logicalMaximum: number;
  /** Two's complement (the logical minimum is negative). */
  signed: boolean;
  /** Extended usages of the enclosing collections, outermost first. */
  path: number[];
}

/** One report's fields in order. */
export interface ReportLayout {
  kind: ReportKind;
  reportId: number;
  bitLength: number;
  /** Bytes of data (report id excluded). */
  byteLength: number;
  fields: Field[];
}

const REPORT_LISTS: Array<[ReportKind, 'inputReports' | 'outputReports' | 'featureReports']> = [
  ['input', 'inputReports'],
  ['output', 'outputReports'],
  ['feature', 'featureReports'],
];

/** The usages an item names, in order (a usage range expanded). */
function itemUsages(item: HIDReportItem): number[] {
  if (item.usages && item.usages.length > 0) return item.usages.map((u) => u >>> 0);
  const lo = item.usageMinimum;
  const hi = item.usageMaximum;
  if (lo == null || hi == null || hi < lo) return [];
  const n = Math.min(hi - lo + 1, MAX_RANGE_USAGES);
  return Array.from({ length: n }, (_, i) => (lo + i) >>> 0);
}

/** The item's logical range, with a maximum that was written as unsigned into a signed item read back unsigned. */
function logicalRange(item: HIDReportItem, bitSize: number): [number, number] {
  const min = item.logicalMinimum ?? 0;
  let max = item.logicalMaximum ?? 0;
  if (max < min && min >= 0 && bitSize > 0 && bitSize <= 32) max = max + 2 ** Math.min(32, Math.max(bitSize, 8));
  return [min, max];
}

/** The fields of one report's items, laid out in order. */
export function fieldsOf(items: HIDReportItem[], paths: number[][] = []): { fields: Field[]; bitLength: number } {
  const fields: Field[] = [];
  let bit = 0;
  items.forEach((item, i) => {
    const size = item.reportSize ?? 0;
    const count = item.reportCount ?? 0;
    const path = paths[i] ?? [];
    const [logicalMinimum, logicalMaximum] = logicalRange(item, size);
    const base = { bitSize: size, logicalMinimum, logicalMaximum, signed: logicalMinimum < 0, path };
    const usages = itemUsages(item);
    if (item.isConstant) {
      fields.push({ ...base, usage: 0, selectors: [], kind: 'constant', bitOffset: bit, bitSize: size * count });
    } else if (item.isArray) {
      for (let j = 0; j < count; j++) fields.push({ ...base, usage: 0, selectors: usages, kind: 'array', bitOffset: bit + j * size });
    } else {
      // HID 1.11 §6.2.2.8: with fewer usages than fields, the last usage applies to the rest.
      for (let j = 0; j < count; j++) {
        const u = usages.length === 0 ? 0 : (usages[Math.min(j, usages.length - 1)] ?? 0);
        fields.push({ ...base, usage: u, selectors: [], kind: 'variable', bitOffset: bit + j * size });
      }
    }
    bit += size * count;
  });
  return { fields, bitLength: bit };
}

function sameItem(a: HIDReportItem, b: HIDReportItem): boolean {
  const key = (x: HIDReportItem) =>
    JSON.stringify([itemUsages(x), x.reportSize ?? 0, x.reportCount ?? 0, x.logicalMinimum ?? 0, x.logicalMaximum ?? 0, !!x.isArray, !!x.isConstant]);
  return key(a) === key(b);
}

/** Where `run` starts in `items` at or after `from` and within `[from, end)`, or −1. */
function findRun(items: HIDReportItem[], run: HIDReportItem[], from: number, end: number): number {
  for (let s = from; s + run.length <= end; s++) {
    let ok = true;
    for (let k = 0; k < run.length && ok; k++) ok = sameItem(items[s + k] as HIDReportItem, run[k] as HIDReportItem);
    if (ok) return s;
  }
  return -1;
}

const reportOf = (c: HIDCollectionInfo, list: 'inputReports' | 'outputReports' | 'featureReports', id: number): HIDReportInfo | undefined =>
  c[list]?.find((r) => (r.reportId ?? 0) === id);

const collectionUsage = (c: HIDCollectionInfo): number => usage(c.usagePage ?? 0, c.usage ?? 0);

/** Marks the items of `c`'s descendants (each a sub-run of `c`'s run `[start, end)`) with their collection paths. */
function assignPaths(
  c: HIDCollectionInfo,
  list: 'inputReports' | 'outputReports' | 'featureReports',
  id: number,
  items: HIDReportItem[],
  paths: number[][],
  path: number[],
  start: number,
  end: number,
): void {
  let cursor = start;
  for (const child of c.children ?? []) {
    const run = reportOf(child, list, id)?.items ?? [];
    if (run.length === 0) continue;
    const s = findRun(items, run, cursor, end);
    if (s < 0) continue;
    const childPath = [...path, collectionUsage(child)];
    for (let k = s; k < s + run.length; k++) paths[k] = childPath;
    assignPaths(child, list, id, items, paths, childPath, s, s + run.length);
    cursor = s + run.length;
  }
}

/** Every report of the device, laid out from its top-level collections. */
export function layoutReports(collections: HIDCollectionInfo[]): ReportLayout[] {
  const layouts: ReportLayout[] = [];
  for (const top of collections) {
    for (const [kind, list] of REPORT_LISTS) {
      for (const report of top[list] ?? []) {
        const id = report.reportId ?? 0;
        if (layouts.some((l) => l.kind === kind && l.reportId === id)) continue;
        const items = report.items ?? [];
        const topPath = [collectionUsage(top)];
        const paths: number[][] = items.map(() => topPath);
        assignPaths(top, list, id, items, paths, topPath, 0, items.length);
        const { fields, bitLength } = fieldsOf(items, paths);
        layouts.push({ kind, reportId: id, bitLength, byteLength: Math.ceil(bitLength / 8), fields });
      }
    }
  }
  return layouts;
}

/** The first report of one of `kinds` that has a field inside a collection with usage `collection`. */
export function findReport(layouts: ReportLayout[], kinds: ReportKind[], collection: number): ReportLayout | undefined {
  for (const kind of kinds) {
    const hit = layouts.find((l) => l.kind === kind && l.fields.some((f) => f.path.includes(collection)));
    if (hit) return hit;
  }
  return undefined;
}

/** A variable field with `u`, optionally inside a collection with usage `within`. */
export function findField(layout: ReportLayout, u: number, within?: number): Field | undefined {
  return layout.fields.find((f) => f.kind === 'variable' && f.usage === u && (within === undefined || f.path.includes(within)));
}

/** The field that selects `u`: an array field listing it, or a variable (bitmask) field of that usage. */
export function findSelector(layout: ReportLayout, u: number, within?: number): Field | undefined {
  const inside = (f: Field) => within === undefined || f.path.includes(within);
  return layout.fields.find((f) => f.kind === 'array' && f.selectors.includes(u) && inside(f)) ?? findField(layout, u, within);
}

/** The range of raw values a field of `bitSize` bits can hold. */
function representable(f: Field): [number, number] {
  const n = Math.min(f.bitSize, 32);
  return f.signed ? [-(2 ** (n - 1)), 2 ** (n - 1) - 1] : [0, 2 ** n - 1];
}

/** Writes `value` (rounded, clamped to what the field's bits can hold) into `bytes`, LSB first. */
export function writeField(bytes: Uint8Array, f: Field, value: number): void {
  if (f.bitSize <= 0 || f.bitSize > 32 || !Number.isFinite(value)) return;
  const [lo, hi] = representable(f);
  const v = Math.min(hi, Math.max(lo, Math.round(value)));
  let raw = v < 0 ? v + 2 ** f.bitSize : v;
  for (let b = 0; b < f.bitSize; b++) {
    const at = f.bitOffset + b;
    const byte = at >> 3;
    if (byte >= bytes.length) return;
    const mask = 1 << (at & 7);
    bytes[byte] = raw % 2 === 1 ? (bytes[byte] as number) | mask : (bytes[byte] as number) & ~mask;
    raw = Math.floor(raw / 2);
  }
}

/** Reads a field from report data (report id excluded), sign-extended when the field is signed; NaN past the end. */
export function readField(data: DataView | Uint8Array, f: Field): number {
  const byteAt = (i: number) => (data instanceof DataView ? data.getUint8(i) : (data[i] as number));
  const length = data.byteLength;
  if (f.bitSize <= 0 || f.bitSize > 32 || (f.bitOffset + f.bitSize + 7) >> 3 > length) return NaN;
  let raw = 0;
  for (let b = f.bitSize - 1; b >= 0; b--) {
    const at = f.bitOffset + b;
    raw = raw * 2 + ((byteAt(at >> 3) >> (at & 7)) & 1);
  }
  return f.signed && raw >= 2 ** (f.bitSize - 1) ? raw - 2 ** f.bitSize : raw;
}

/** A field's value for `fraction` in [−1, 1] of its logical range's positive or negative end. */
export function scaledSigned(f: Field, fraction: number): number {
  const u = Math.min(1, Math.max(-1, Number.isFinite(fraction) ? fraction : 0));
  return u >= 0 ? Math.round(u * f.logicalMaximum) : Math.round(u * -f.logicalMinimum);
}

/** Builds one report's data by usage. */
export class ReportWriter {
  readonly data: Uint8Array;
  /** Usages asked for that the report does not have (a descriptor without an optional field). */
  readonly missing: number[] = [];

  constructor(readonly layout: ReportLayout) {
    this.data = new Uint8Array(layout.byteLength);
  }

  /** Sets the variable field `u` (inside `within`) to a raw value. */
  set(u: number, value: number, within?: number): this {
    const f = findField(this.layout, u, within);
    if (f) writeField(this.data, f, value);
    else this.missing.push(u);
    return this;
  }

  /** Sets the variable field `u` to `fraction` of its logical range (see `scaledSigned`). */
  setFraction(u: number, fraction: number, within?: number): this {
    const f = findField(this.layout, u, within);
    if (f) writeField(this.data, f, scaledSigned(f, fraction));
    else this.missing.push(u);
    return this;
  }

  /** Sets the variable field `u` to all ones (HID's "infinite" / "null" for a duration). */
  setAllOnes(u: number, within?: number): this {
    const f = findField(this.layout, u, within);
    if (f) writeField(this.data, f, f.signed ? -1 : 2 ** f.bitSize - 1);
    else this.missing.push(u);
    return this;
  }

  /** Selects the usage `u`: in an array field its index, in a bitmask its bit. */
  select(u: number, within?: number): this {
    const f = findSelector(this.layout, u, within);
    if (!f) this.missing.push(u);
    else if (f.kind === 'array') writeField(this.data, f, f.logicalMinimum + f.selectors.indexOf(u));
    else writeField(this.data, f, 1);
    return this;
  }
}

/** A report to send: `output` with `sendReport`, `feature` with `sendFeatureReport`; `data` excludes the report id. */
export interface OutReport {
  kind: 'output' | 'feature';
  reportId: number;
  data: Uint8Array;
  /** What it is, for logs and errors. */
  what: string;
}

/** The writer's report, ready to send. */
export function outReport(w: ReportWriter, what: string): OutReport {
  return { kind: w.layout.kind === 'feature' ? 'feature' : 'output', reportId: w.layout.reportId, data: w.data, what };
}
