//! The Logitech "classic" force-feedback protocol of the Driving Force Pro,
//! Driving Force GT, G25, G27 and G29 (vendor 0x046d): fixed 7-byte output
//! reports (report id 0), as the Linux `hid-lg4ff` driver sends them
//! (drivers/hid/hid-lg4ff.c; the function each report mirrors is named at
//! its builder).
//!
//! Sign convention: the force byte is 0x80 for no force, above it pushes
//! the rim anticlockwise (left), below clockwise (right); the kernel adds
//! the signed level to 0x80 (`lg4ff_play`), and the protocol notes for
//! these wheels give 0x00 = full right, 0xFF = full left. So a force
//! fraction f in [−1, 1], positive = left, is `0x80 + round(127·f)`.
//!
//! Steering angle: the G25/G27/DFGT/G29 firmware limits the rotation to
//! the range set with `0xf8 0x81` and spreads the X axis over it; the DFP
//! spreads it over its coarse range (900° or 200°) whatever the fine limit
//! (which is why the kernel rescales the DFP's axis, `lg4ff_adjust_dfp_x_axis`).
//!
//! A wheel that enumerates as the Driving Force / EX (product 0xc294) is a
//! multimode wheel in compatibility mode (or a real DF-EX, which has no
//! range command); it is switched to its native mode with the model's
//! command (`lg4ff_mode_switch_*`), after which it re-enumerates.
//!
//! Pure: report bytes and numbers only.

export const LOGITECH_VENDOR_ID = 0x046d;

/** The Driving Force / EX product id, and the id of a multimode wheel in compatibility mode. */
export const DRIVING_FORCE_EX_ID = 0xc294;

export interface Lg4ffModel {
  productId: number;
  name: string;
  /** How the range is set (`lg4ff_set_range_g25` or `lg4ff_set_range_dfp`). */
  rangeCommand: 'g25' | 'dfp';
  /** The range limits the kernel accepts, degrees. */
  minRangeDeg: number;
  maxRangeDeg: number;
  /**
   * Peak motor torque at the rim, N·m (approximate published figures). The
   * force sent is τ / peak: a peak set too high only weakens the guidance,
   * so where figures differ the higher one is kept.
   */
  peakNm: number;
  /** Where the X axis is if the descriptor does not say: LSB-first bit offset and size in report 0. */
  axisBits: { offset: number; size: number };
}

/** The wheels this module drives, by product id (hid-ids.h, the kernel's `lg4ff_devices`). */
export const LG4FF_MODELS: readonly Lg4ffModel[] = [
  { productId: 0xc298, name: 'Logitech Driving Force Pro', rangeCommand: 'dfp', minRangeDeg: 40, maxRangeDeg: 900, peakNm: 2.0, axisBits: { offset: 0, size: 14 } },
  { productId: 0xc299, name: 'Logitech G25', rangeCommand: 'g25', minRangeDeg: 40, maxRangeDeg: 900, peakNm: 2.5, axisBits: { offset: 26, size: 14 } },
  { productId: 0xc29a, name: 'Logitech Driving Force GT', rangeCommand: 'g25', minRangeDeg: 40, maxRangeDeg: 900, peakNm: 2.2, axisBits: { offset: 32, size: 14 } },
  { productId: 0xc29b, name: 'Logitech G27', rangeCommand: 'g25', minRangeDeg: 40, maxRangeDeg: 900, peakNm: 2.5, axisBits: { offset: 26, size: 14 } },
  { productId: 0xc24f, name: 'Logitech G29', rangeCommand: 'g25', minRangeDeg: 40, maxRangeDeg: 900, peakNm: 2.2, axisBits: { offset: 32, size: 16 } },
];

export function lg4ffModel(vendorId: number, productId: number): Lg4ffModel | null {
  if (vendorId !== LOGITECH_VENDOR_ID) return null;
  return LG4FF_MODELS.find((m) => m.productId === productId) ?? null;
}

/** The report length of every command. */
export const REPORT_BYTES = 7;

const report = (...bytes: number[]): Uint8Array => {
  const r = new Uint8Array(REPORT_BYTES);
  r.set(bytes.slice(0, REPORT_BYTES).map((b) => b & 0xff));
  return r;
};

/** The force byte for a fraction in [−1, 1], positive = left (0x80 = none); NaN → none. */
export function forceByte(fraction: number): number {
  const f = Number.isFinite(fraction) ? Math.min(1, Math.max(-1, fraction)) : 0;
  return 0x80 + Math.round(127 * f);
}

/**
 * Constant force in slot 1, "download and play" (`lg4ff_play`, FF_CONSTANT):
 * `11 08 xx 80 00 00 00`. Zero force is the slot's stop command instead,
 * as the kernel does.
 */
export function constantForce(fraction: number): Uint8Array {
  const x = forceByte(fraction);
  return x === 0x80 ? stopForce() : report(0x11, 0x08, x, 0x80);
}

/** Stop the force in slot 1 (`lg4ff_play` with no force): `13 00 00 00 00 00 00`. */
export function stopForce(): Uint8Array {
  return report(0x13);
}

/** Autocentre spring off (`lg4ff_set_autocenter_default` with magnitude 0): `f5 00 00 00 00 00 00`. */
export function autocenterOff(): Uint8Array {
  return report(0xf5);
}

/** The range the model can be set to, degrees (whole degrees within its limits). */
export function clampRange(model: Lg4ffModel, rangeDeg: number): number {
  const r = Number.isFinite(rangeDeg) ? Math.round(rangeDeg) : model.maxRangeDeg;
  return Math.min(model.maxRangeDeg, Math.max(model.minRangeDeg, r));
}

/** G25/G27/DFGT/G29 range (`lg4ff_set_range_g25`): `f8 81 lo hi 00 00 00`. */
export function setRangeG25(rangeDeg: number): Uint8Array {
  return report(0xf8, 0x81, rangeDeg & 0xff, (rangeDeg >> 8) & 0xff);
}

/**
 * Driving Force Pro range (`lg4ff_set_range_dfp`): the coarse limit
 * `f8 03` (900°) or `f8 02` (200°), then the fine limit `81 0b …` that
 * narrows it (all zeros at exactly 200° or 900°).
 */
export function setRangeDfp(rangeDeg: number): Uint8Array[] {
  const full = rangeDeg > 200 ? 900 : 200;
  const coarse = report(0xf8, full === 900 ? 0x03 : 0x02);
  if (rangeDeg === 200 || rangeDeg === 900) return [coarse, report(0x81, 0x0b)];
  const startLeft = Math.floor(((full - rangeDeg + 1) * 2047) / full);
  const startRight = 0xfff - startLeft;
  const fine = report(0x81, 0x0b, startLeft >> 4, startRight >> 4, 0xff, ((startRight & 0xe) << 4) | (startLeft & 0xe), 0xff);
  return [coarse, fine];
}

/** The reports that set the model's range. */
export function setRange(model: Lg4ffModel, rangeDeg: number): Uint8Array[] {
  const r = clampRange(model, rangeDeg);
  return model.rangeCommand === 'dfp' ? setRangeDfp(r) : [setRangeG25(r)];
}

/** The range the X axis spans once `rangeDeg` is set, degrees (the DFP's coarse range; the set range otherwise). */
export function axisSpanDeg(model: Lg4ffModel, rangeDeg: number): number {
  const r = clampRange(model, rangeDeg);
  return model.rangeCommand === 'dfp' ? (r > 200 ? 900 : 200) : r;
}

/** The reports that take over the wheel: autocentre off, then the range. */
export function initReports(model: Lg4ffModel, rangeDeg: number): Uint8Array[] {
  return [autocenterOff(), ...setRange(model, rangeDeg)];
}

/**
 * Native-mode switch for a multimode wheel found in compatibility mode
 * (`lg4ff_mode_switch_ext09_*`, `_ext16_g25`, `_ext01_dfp`): "revert mode on
 * USB reset" then "switch with detach" for the G27, DFGT and G29, one
 * command for the G25 and the DFP. The wheel then re-enumerates under its
 * own product id.
 */
export function nativeModeSwitch(model: Lg4ffModel): Uint8Array[] {
  const revert = report(0xf8, 0x0a);
  switch (model.productId) {
    case 0xc24f:
      return [revert, report(0xf8, 0x09, 0x05, 0x01, 0x01)];
    case 0xc29b:
      return [revert, report(0xf8, 0x09, 0x04, 0x01)];
    case 0xc29a:
      return [revert, report(0xf8, 0x09, 0x03, 0x01)];
    case 0xc299:
      return [report(0xf8, 0x10)];
    default:
      return [report(0xf8, 0x01)];
  }
}
