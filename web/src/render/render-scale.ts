//! Dynamic resolution for the driver's-eye view: the WebGL canvas is drawn
//! at a lower resolution while frames come too slowly (a software renderer,
//! a busy machine), and back at full resolution when they come at the
//! display rate again. Fill rate is what a software renderer runs out of;
//! a quarter of the pixels draws about three times as fast.
//!
//! Pure: fed the time between drawn frames, it answers the scale to use.

/** Resolution scales to choose from, full first. */
export const RENDER_SCALES = [1, 0.75, 0.5] as const;
/** Frames slower than this on average (under 40 fps) step the resolution down, ms. */
export const SLOW_FRAME_MS = 25;
/** Frames this fast on average (the display's own rate) may step it back up, ms. */
export const FAST_FRAME_MS = 18;
/** Frames averaged before a decision (about half a second at 60 fps). */
const WINDOW_FRAMES = 30;
/** After stepping down, stay at least this long before trying a finer scale, ms. */
const HOLD_AFTER_DOWN_MS = 8000;
/** A gap this long is a stall (tab hidden, paused page), not a slow frame, ms. */
const STALL_MS = 250;

export class RenderScale {
  private level = 0;
  private sum_ms = 0;
  private n = 0;
  private heldUntil_ms = -Infinity;

  /** The scale in force. */
  get scale(): number {
    return RENDER_SCALES[this.level] ?? 1;
  }

  /** One frame drawn `dt_ms` after the last, at `now_ms`; true when the scale changed. */
  frame(dt_ms: number, now_ms: number): boolean {
    if (!(dt_ms > 0) || dt_ms > STALL_MS) return false;
    this.sum_ms += dt_ms;
    this.n++;
    if (this.n < WINDOW_FRAMES) return false;
    const mean = this.sum_ms / this.n;
    this.sum_ms = 0;
    this.n = 0;
    if (mean > SLOW_FRAME_MS && this.level < RENDER_SCALES.length - 1) {
      this.level++;
      this.heldUntil_ms = now_ms + HOLD_AFTER_DOWN_MS;
      return true;
    }
    if (mean < FAST_FRAME_MS && this.level > 0 && now_ms >= this.heldUntil_ms) {
      this.level--;
      return true;
    }
    return false;
  }
}
