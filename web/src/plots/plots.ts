//! uPlot charts of a session: the path through the cone sets (paper
//! Figs. 9–10) and the heading along the course (Fig. 12), both with the
//! expert's path when the server gives one; driver vs expert steering
//! (Fig. 8), speed (Fig. 11), guidance torque and authority. Events are
//! markers on every time axis, with labels stacked so they never overlap
//! (those that do not fit are left to the marker's tooltip). The path chart
//! draws the session's served `Geometry` (road, cone sets, and the cones
//! indexed like `cone_hit` events).

import uPlot from 'uplot';
import type { Geometry } from '../api/types';
import type { TimedEvent, TraceColumns } from '../lib/trace';
import { eventLabel, eventTimeText, forwardPath } from '../lib/trace';
import { LABEL_ROWS, layoutLabels, markersNear } from './labels';

const AXIS = { stroke: '#8b96a3', grid: { stroke: '#2c343f', width: 1 }, ticks: { stroke: '#2c343f' } };
const COLORS = { driver: '#58a6ff', expert: '#3fb950', hand: '#8b96a3', speed: '#f0b429', cmd: '#8b96a3', torque: '#ff7b72', authority: '#d2a8ff', reason: '#ff4d6d', heading: '#58a6ff' };

export interface Chart {
  plot: uPlot;
  /** What the x axis is: session time, s, or x along the course, m (the replay puts its cursor by it). */
  axis: 'time' | 'x';
  dispose: () => void;
}

/** The expert's path along the course, for the path and heading charts. */
export interface ExpertTrace {
  x_m: number[];
  y_m: number[];
  heading_deg: number[];
}

function eventColor(e: TimedEvent): string {
  switch (e.event.kind) {
    case 'cone_hit':
      return '#f85149';
    case 'watchdog':
      return '#f0b429';
    case 'finished':
      return '#3fb950';
    default:
      return '#8b96a3';
  }
}

/** Label row height and font size, CSS px. */
const LABEL_ROW_PX = 13;
const LABEL_FONT_PX = 10;

/**
 * Every event as a dashed vertical line at its time (an event between ticks
 * whose tick is not known exactly also shades the span it may be in);
 * labels laid out by `layoutLabels`; hovering near markers shows their
 * times and labels in a tooltip.
 */
function eventMarkers(events: readonly TimedEvent[]): uPlot.Plugin {
  const timed = events.filter((e) => e.t_s != null);
  let tip: HTMLDivElement | null = null;
  return {
    hooks: {
      init: (u: uPlot) => {
        tip = document.createElement('div');
        tip.className = 'event-tip';
        tip.hidden = true;
        u.over.append(tip);
      },
      draw: (u: uPlot) => {
        const c = u.ctx;
        const px = devicePixelRatio;
        const { top, height } = u.bbox;
        c.save();
        c.lineWidth = px;
        c.font = `${LABEL_FONT_PX * px}px system-ui, sans-serif`;
        const xs = timed.map((e) => u.valToPos(e.t_s!, 'x', true));
        timed.forEach((e, i) => {
          const x = xs[i]!;
          if (!Number.isFinite(x)) return;
          c.strokeStyle = eventColor(e);
          if (e.until_s != null) {
            const x2 = u.valToPos(e.until_s, 'x', true);
            c.fillStyle = c.strokeStyle;
            c.globalAlpha = 0.08;
            c.fillRect(x, top, x2 - x, height);
            c.globalAlpha = 1;
          }
          c.setLineDash([4 * px, 3 * px]);
          c.beginPath();
          c.moveTo(x, top);
          c.lineTo(x, top + height);
          c.stroke();
        });
        c.setLineDash([]);
        const texts = timed.map((e) => eventLabel(e.event));
        const rows = layoutLabels(texts.map((t, i) => ({ x: (xs[i] ?? 0) + 3 * px, width: c.measureText(t).width + 4 * px })), LABEL_ROWS);
        let shown = 0;
        rows.forEach((row, i) => {
          const x = xs[i];
          if (row == null || x == null || !Number.isFinite(x)) return;
          shown++;
          const y = top + (3 + row * LABEL_ROW_PX) * px;
          const w = c.measureText(texts[i]!).width;
          c.fillStyle = 'rgba(23,27,33,0.85)';
          c.fillRect(x + 2 * px, y - px, w + 4 * px, (LABEL_ROW_PX - 1) * px);
          c.fillStyle = eventColor(timed[i]!);
          c.textBaseline = 'top';
          c.fillText(texts[i]!, x + 4 * px, y);
        });
        c.restore();
        // For tests and tooling: markers drawn, labels shown and left to the tooltip.
        u.root.dataset.markers = String(timed.length);
        u.root.dataset.labels = String(shown);
        u.root.dataset.labelsLeftOut = String(timed.length - shown);
      },
      setCursor: (u: uPlot) => {
        if (!tip) return;
        const left = u.cursor.left ?? -1;
        if (left < 0) {
          tip.hidden = true;
          return;
        }
        const near = markersNear(timed.map((e) => u.valToPos(e.t_s!, 'x')), left, 6);
        if (near.length === 0) {
          tip.hidden = true;
          return;
        }
        tip.replaceChildren(...near.slice(0, 8).map((i) => {
          const d = document.createElement('div');
          const e = timed[i]!;
          d.textContent = `${eventTimeText(e)} s · ${eventLabel(e.event)}`;
          return d;
        }), ...(near.length > 8 ? [Object.assign(document.createElement('div'), { textContent: `… and ${near.length - 8} more` })] : []));
        tip.style.left = `${Math.min(left + 10, u.over.clientWidth - 180)}px`;
        tip.style.top = `${Math.max(0, (u.cursor.top ?? 0) - 10)}px`;
        tip.hidden = false;
      },
    },
  };
}

function responsive(el: HTMLElement, plot: uPlot, height: number): () => void {
  const ro = new ResizeObserver(() => plot.setSize({ width: Math.max(200, el.clientWidth - 16), height }));
  ro.observe(el);
  return () => {
    ro.disconnect();
    plot.destroy();
  };
}

function make(el: HTMLElement, opts: Omit<uPlot.Options, 'width' | 'height'>, data: uPlot.AlignedData, axis: Chart['axis'], height = 260): Chart {
  // For tests and tooling: the y range in force (uPlot settles its scales on the first draw).
  const yScale: uPlot.Plugin = {
    hooks: {
      draw: (u: uPlot) => {
        const y = u.scales.y;
        if (y?.min != null && y.max != null) el.dataset.yScale = `${y.min.toFixed(2)},${y.max.toFixed(2)}`;
      },
    },
  };
  const plot = new uPlot({ width: Math.max(200, el.clientWidth - 16), height, ...opts, plugins: [...(opts.plugins ?? []), yScale] }, data, el);
  // For tests and tooling: how many points each chart holds.
  el.dataset.points = String(data[0]?.length ?? 0);
  el.dataset.series = String(data.length - 1);
  return { plot, axis, dispose: responsive(el, plot, height) };
}

/** Time-series chart with event markers. */
export function timeChart(
  el: HTMLElement,
  t: number[],
  series: Array<{ label: string; values: Array<number | null>; stroke: string; scale?: string; dash?: number[] }>,
  events: readonly TimedEvent[],
  yLabel: string,
  y2Label?: string,
  /** A fixed y range (else uPlot's from the data). */
  yRange?: [number, number],
): Chart {
  const axes: uPlot.Axis[] = [{ ...AXIS, label: 'time, s' }, { ...AXIS, label: yLabel, scale: 'y' }];
  if (y2Label) axes.push({ ...AXIS, label: y2Label, scale: 'y2', side: 1, grid: { show: false } });
  return make(
    el,
    {
      scales: { x: { time: false }, y: yRange ? { range: yRange } : {}, ...(y2Label ? { y2: { range: [0, 1.05] } } : {}) },
      axes,
      series: [{ label: 't, s' }, ...series.map((s) => ({ label: s.label, stroke: s.stroke, width: 1.5, scale: s.scale ?? 'y', dash: s.dash, spanGaps: false }))],
      plugins: [eventMarkers(events)],
      legend: { live: true },
      cursor: { sync: { key: 'review-time' } },
    },
    [t, ...series.map((s) => s.values)] as uPlot.AlignedData,
    'time',
  );
}

/** A place to mark on the path chart (where a fail reason happened). */
export interface PathMark {
  x_m: number;
  y_m: number;
  /** A short label drawn beside the mark. */
  label: string;
}

/**
 * The path from above: y (left) against x (along the course), with the
 * road, cone sets and hit cones; one line per attempt (a reset starts
 * one); `marks` (fail reasons) as red crosses with their labels.
 */
export function pathChart(el: HTMLElement, geometry: Geometry, cols: TraceColumns, runs: ReadonlyArray<[number, number]>, hitCones: ReadonlySet<number>, marks: readonly PathMark[] = [], expert: ExpertTrace | null = null): Chart {
  const paths = (runs.length ? runs : [[0, 0] as [number, number]]).map(([a, b]) => forwardPath(cols.x_m.slice(a, b), cols.y_m.slice(a, b)));
  const all = expert ? [...paths, forwardPath(expert.x_m, expert.y_m)] : paths;
  const data: uPlot.AlignedData = all.length === 1 ? [all[0]![0], all[0]![1]] : uPlot.join(all.map(([xs, ys]) => [xs, ys] as uPlot.AlignedData));
  const PALETTE = [COLORS.driver, '#d2a8ff', '#f0b429', '#3fb950', '#ff7b72'];
  const { course, cones } = geometry;
  const road = course.road;
  const drawCourse: uPlot.Plugin = {
    hooks: {
      drawAxes: (u: uPlot) => {
        const c = u.ctx;
        const X = (v: number) => u.valToPos(v, 'x', true);
        const Y = (v: number) => u.valToPos(v, 'y', true);
        c.save();
        c.beginPath();
        c.rect(u.bbox.left, u.bbox.top, u.bbox.width, u.bbox.height);
        c.clip();
        c.fillStyle = 'rgba(120,130,140,0.18)';
        c.fillRect(X(road.x_start_m), Y(road.y_max_m), X(road.x_end_m) - X(road.x_start_m), Y(road.y_min_m) - Y(road.y_max_m));
        c.fillStyle = 'rgba(255,140,0,0.2)';
        for (const s of course.cone_sets) c.fillRect(X(s.x_start_m), Y(s.y_max_m), X(s.x_end_m) - X(s.x_start_m), Y(s.y_min_m) - Y(s.y_max_m));
        c.strokeStyle = '#3fb950';
        c.lineWidth = 2 * devicePixelRatio;
        c.beginPath();
        c.moveTo(X(course.finish_x_m), Y(road.y_min_m));
        c.lineTo(X(course.finish_x_m), Y(road.y_max_m));
        c.stroke();
        cones.forEach((cone, i) => {
          const hit = hitCones.has(i);
          c.fillStyle = hit ? '#f85149' : '#ff8c1a';
          c.beginPath();
          c.arc(X(cone.x_m), Y(cone.y_m), (hit ? 4.5 : 2.5) * devicePixelRatio, 0, Math.PI * 2);
          c.fill();
        });
        c.restore();
      },
      // Over the path, so a reason's place stays visible.
      draw: (u: uPlot) => {
        if (marks.length === 0) return;
        const c = u.ctx;
        const px = devicePixelRatio;
        c.save();
        c.beginPath();
        c.rect(u.bbox.left, u.bbox.top, u.bbox.width, u.bbox.height);
        c.clip();
        c.strokeStyle = COLORS.reason;
        c.fillStyle = COLORS.reason;
        c.lineWidth = 2 * px;
        c.font = `${10 * px}px system-ui, sans-serif`;
        marks.forEach((m, i) => {
          const x = u.valToPos(m.x_m, 'x', true);
          const y = u.valToPos(m.y_m, 'y', true);
          if (!Number.isFinite(x) || !Number.isFinite(y)) return;
          const r = 5 * px;
          c.beginPath();
          c.moveTo(x - r, y - r);
          c.lineTo(x + r, y + r);
          c.moveTo(x - r, y + r);
          c.lineTo(x + r, y - r);
          c.stroke();
          // Labels alternate above and below so neighbours do not overlap.
          c.fillText(m.label, x + 6 * px, y + (i % 2 === 0 ? -6 : 14) * px);
        });
        c.restore();
      },
    },
  };
  el.dataset.marks = String(marks.length);
  return make(
    el,
    {
      scales: { x: { time: false, range: [road.x_start_m, road.x_end_m] }, y: { range: [road.y_min_m - 0.5, road.y_max_m + 0.5] } },
      axes: [{ ...AXIS, label: 'x along the course, m' }, { ...AXIS, label: 'y (left), m' }],
      series: [
        { label: 'x, m' },
        ...paths.map((_, i) => ({ label: paths.length === 1 ? 'path y, m' : `attempt ${i + 1}, y m`, stroke: i === paths.length - 1 ? COLORS.driver : PALETTE[(i % (PALETTE.length - 1)) + 1], width: 2, spanGaps: true })),
        ...(expert ? [{ label: 'expert, y m', stroke: COLORS.expert, width: 1.5, dash: [6, 4], spanGaps: true }] : []),
      ],
      plugins: [drawCourse],
      legend: { live: true },
    },
    data,
    'x',
    240,
  );
}

/**
 * Heading along the course (cf. paper Fig. 12): the car's heading, °,
 * against x, one line per attempt, and the expert's when there is one.
 */
export function headingChart(el: HTMLElement, geometry: Geometry | null, cols: TraceColumns, runs: ReadonlyArray<[number, number]>, expert: ExpertTrace | null = null): Chart {
  const lines = (runs.length ? runs : [[0, 0] as [number, number]]).map(([a, b]) => forwardPath(cols.x_m.slice(a, b), cols.heading_deg.slice(a, b)));
  const all = expert ? [...lines, forwardPath(expert.x_m, expert.heading_deg)] : lines;
  const data: uPlot.AlignedData = all.length === 1 ? [all[0]![0], all[0]![1]] : uPlot.join(all.map(([xs, ys]) => [xs, ys] as uPlot.AlignedData));
  const road = geometry?.course.road;
  return make(
    el,
    {
      scales: { x: { time: false, ...(road ? { range: [road.x_start_m, road.x_end_m] as [number, number] } : {}) }, y: {} },
      axes: [{ ...AXIS, label: 'x along the course, m' }, { ...AXIS, label: 'heading, ° (left +)' }],
      series: [
        { label: 'x, m' },
        ...lines.map((_, i) => ({ label: lines.length === 1 ? 'heading, °' : `attempt ${i + 1}, °`, stroke: i === lines.length - 1 ? COLORS.heading : '#8b96a3', width: 1.5, spanGaps: true })),
        ...(expert ? [{ label: 'expert, °', stroke: COLORS.expert, width: 1.5, dash: [6, 4], spanGaps: true }] : []),
      ],
      legend: { live: true },
    },
    data,
    'x',
    220,
  );
}

export { COLORS };
