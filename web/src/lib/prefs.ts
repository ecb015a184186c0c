//! A driver's choices, remembered in localStorage: which view of the
//! course they drive and replay with (the top-down map or the
//! driver's-eye view), the keyboard steering rate and whether the drive
//! page's sound is muted.

import { KEY_STEER_RATE_DEGPS, KEY_STEER_RATES_DEGPS } from './input';

export type ViewKind = 'top' | 'eye';

/** localStorage key of the choice. */
export const VIEW_KEY = 'drivecoach.view';
/** The key that switches the view on the drive and review pages (`KeyboardEvent.code`). */
export const VIEW_TOGGLE_KEY = 'KeyV';

/** A stored value as a view; anything unknown is the top-down view. */
export function parseView(stored: string | null | undefined): ViewKind {
  return stored === 'eye' ? 'eye' : 'top';
}

export function otherView(v: ViewKind): ViewKind {
  return v === 'eye' ? 'top' : 'eye';
}

export function loadView(): ViewKind {
  try {
    return parseView(localStorage.getItem(VIEW_KEY));
  } catch {
    return 'top';
  }
}

export function saveView(v: ViewKind): void {
  try {
    localStorage.setItem(VIEW_KEY, v);
  } catch {
    /* storage off: the choice lasts for this page only */
  }
}

export function viewLabel(v: ViewKind): string {
  return v === 'eye' ? "driver's eye" : 'top-down';
}

/** localStorage key of the keyboard steering rate, °/s. */
export const KEY_RATE_KEY = 'drivecoach.keyRateDegps';
/** A stored rate if it is one of the choices, else the default. */
export function parseKeyRate(stored: string | null | undefined): number {
  const v = Number(stored);
  return (KEY_STEER_RATES_DEGPS as readonly number[]).includes(v) ? v : KEY_STEER_RATE_DEGPS;
}

export function loadKeyRate(): number {
  try {
    return parseKeyRate(localStorage.getItem(KEY_RATE_KEY));
  } catch {
    return KEY_STEER_RATE_DEGPS;
  }
}

export function saveKeyRate(degps: number): void {
  try {
    localStorage.setItem(KEY_RATE_KEY, String(degps));
  } catch {
    /* storage off */
  }
}

/** localStorage key of the drive page's mute. */
export const MUTE_KEY = 'drivecoach.muted';
/** The key that mutes and unmutes the drive page (`KeyboardEvent.code`). */
export const MUTE_TOGGLE_KEY = 'KeyM';

/** A stored mute: only `"true"` mutes (the default is sound on). */
export function parseMuted(stored: string | null | undefined): boolean {
  return stored === 'true';
}

export function loadMuted(): boolean {
  try {
    return parseMuted(localStorage.getItem(MUTE_KEY));
  } catch {
    return false;
  }
}

export function saveMuted(muted: boolean): void {
  try {
    localStorage.setItem(MUTE_KEY, String(muted));
  } catch {
    /* storage off: the choice lasts for this page only */
  }
}
