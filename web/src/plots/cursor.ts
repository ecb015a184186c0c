//! The replay's marks on a chart, as elements over the plot (moving them
//! redraws nothing): a vertical cursor line at an x value, and optionally
//! a dot at (x, y) — the car on the path chart.

import type { Chart } from './plots';

export class PlotCursor {
  private readonly line = document.createElement('div');
  private readonly dot: HTMLDivElement | null;

  constructor(
    private readonly chart: Chart,
    withDot = false,
  ) {
    this.line.className = 'replay-cursor';
    chart.plot.over.append(this.line);
    this.dot = withDot ? document.createElement('div') : null;
    if (this.dot) {
      this.dot.className = 'replay-car';
      chart.plot.over.append(this.dot);
    }
  }

  /** Puts the line at `x` (in the chart's x units) and the dot at (`x`, `y`); hides what is off the chart. */
  set(x: number, y?: number): void {
    const u = this.chart.plot;
    const left = u.valToPos(x, 'x');
    const inside = Number.isFinite(left) && left >= 0 && left <= u.over.clientWidth;
    this.line.hidden = !inside;
    if (inside) this.line.style.transform = `translateX(${left.toFixed(1)}px)`;
    u.root.dataset.cursorX = x.toFixed(2);
    if (this.dot) {
      const top = y == null ? NaN : u.valToPos(y, 'y');
      const shown = inside && Number.isFinite(top);
      this.dot.hidden = !shown;
      if (shown) this.dot.style.transform = `translate(${left.toFixed(1)}px, ${top.toFixed(1)}px)`;
    }
  }
}
