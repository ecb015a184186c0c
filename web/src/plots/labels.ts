//! Event labels on a time chart without a smear: each label goes to the
//! first row where it does not overlap the one before it; labels that find
//! no row within `maxRows` are left out (their marker stays, and its
//! tooltip names it). Pure: positions and widths in, rows out.

export interface LabelBox {
  /** Left edge, px. */
  x: number;
  /** Width, px. */
  width: number;
}

/** Rows stacked under the top of the chart. */
export const LABEL_ROWS = 3;
/** Space kept between labels on a row, px. */
export const LABEL_GAP_PX = 6;

/**
 * The row of each label (0 = top), or null for a label left out. Labels
 * are taken in the order given (by time), so earlier events keep their
 * label when later ones crowd in.
 */
export function layoutLabels(labels: readonly LabelBox[], maxRows = LABEL_ROWS, gap_px = LABEL_GAP_PX): Array<number | null> {
  const rowEnd: number[] = Array.from({ length: maxRows }, () => -Infinity);
  return labels.map(({ x, width }) => {
    const row = rowEnd.findIndex((end) => end + gap_px <= x);
    if (row < 0) return null;
    rowEnd[row] = x + width;
    return row;
  });
}

/** Markers within `radius_px` of a cursor at `x_px`, nearest first (for a tooltip). */
export function markersNear(xs: readonly number[], x_px: number, radius_px = 5): number[] {
  return xs
    .map((x, i) => [Math.abs(x - x_px), i] as const)
    .filter(([d]) => d <= radius_px)
    .sort((a, b) => a[0] - b[0])
    .map(([, i]) => i);
}
