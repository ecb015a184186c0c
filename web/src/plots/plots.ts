//! uPlot charts of a session: the path through the cone sets (paper
//! Figs. 9–10), driver vs expert steering (Fig. 8), speed (Fig. 11),
//! guidance torque and authority; events are drawn as markers on every time
//! axis. The path chart draws the session's served `Geometry` (road, cone
//! sets, and the cones indexed like `cone_hit` events).

import uPlot from 'uplot';
import type { Geometry } from '../api/types';
import type { TimedEvent, TraceColumns } from '../lib/trace';
import { eventLabel, forwardPath } from '../lib/trace';

const AXIS = { stroke: '#8b96a3', grid: { stroke: '#2c343f', width: 1 }, ticks: { stroke: '#2c343f' } };
const COLORS = { driver: '#58a6ff', expert: '#3fb950', hand: '#8b96a3', speed: '#f0b429', cmd: '#8b96a3', torque: '#ff7b72', authority: '#d2a8ff', reason: '#ff4d6d' };

export interface Chart {
  plot: uPlot;
  dispose: () => void;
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

/** Vertical lines at event times (cone hits, watchdog, control commands). */
function eventMarkers(events: readonly TimedEvent[]): uPlot.Plugin {
  return {
    hooks: {
      draw: (u: uPlot) => {
        const c = u.ctx;
        const { top, height } = u.bbox;
        c.save();
        c.lineWidth = 1 * devicePixelRatio;
        c.font = `${10 * devicePixelRatio}px system-ui, sans-serif`;
        for (const e of events) {
          if (e.event.kind === 'set_entered' && events.length > 40) continue;
          if (e.t_s == null) continue;
          const x = u.valToPos(e.t_s, 'x', true);
          if (!Number.isFinite(x)) continue;
          c.strokeStyle = eventColor(e);
          c.fillStyle = c.strokeStyle;
          c.setLineDash([4 * devicePixelRatio, 3 * devicePixelRatio]);
          c.beginPath();
          c.moveTo(x, top);
          c.lineTo(x, top + height);
          c.stroke();
          c.setLineDash([]);
          c.save();
          c.translate(x + 3 * devicePixelRatio, top + 4 * devicePixelRatio);
          c.rotate(Math.PI / 2);
          c.fillText(eventLabel(e.event), 0, 0);
          c.restore();
        }
        c.restore();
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

function make(el: HTMLElement, opts: Omit<uPlot.Options, 'width' | 'height'>, data: uPlot.AlignedData, height = 260): Chart {
  const plot = new uPlot({ width: Math.max(200, el.clientWidth - 16), height, ...opts }, data, el);
  // For tests and tooling: how many points each chart holds.
  el.dataset.points = String(data[0]?.length ?? 0);
  el.dataset.series = String(data.length - 1);
  return { plot, dispose: responsive(el, plot, height) };
}

/** Time-series chart with event markers. */
export function timeChart(
  el: HTMLElement,
  t: number[],
  series: Array<{ label: string; values: Array<number | null>; stroke: string; scale?: string; dash?: number[] }>,
  events: readonly TimedEvent[],
  yLabel: string,
  y2Label?: string,
): Chart {
  const axes: uPlot.Axis[] = [{ ...AXIS, label: 'time, s' }, { ...AXIS, label: yLabel, scale: 'y' }];
  if (y2Label) axes.push({ ...AXIS, label: y2Label, scale: 'y2', side: 1, grid: { show: false } });
  return make(
    el,
    {
      scales: { x: { time: false }, y: {}, ...(y2Label ? { y2: { range: [0, 1.05] } } : {}) },
      axes,
      series: [{ label: 't, s' }, ...series.map((s) => ({ label: s.label, stroke: s.stroke, width: 1.5, scale: s.scale ?? 'y', dash: s.dash, spanGaps: false }))],
      plugins: [eventMarkers(events)],
      legend: { live: true },
      cursor: { sync: { key: 'review-time' } },
    },
    [t, ...series.map((s) => s.values)] as uPlot.AlignedData,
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
export function pathChart(el: HTMLElement, geometry: Geometry, cols: TraceColumns, runs: ReadonlyArray<[number, number]>, hitCones: ReadonlySet<number>, marks: readonly PathMark[] = []): Chart {
  const paths = (runs.length ? runs : [[0, 0] as [number, number]]).map(([a, b]) => forwardPath(cols.x_m.slice(a, b), cols.y_m.slice(a, b)));
  const data: uPlot.AlignedData = paths.length === 1 ? [paths[0]![0], paths[0]![1]] : uPlot.join(paths.map(([xs, ys]) => [xs, ys] as uPlot.AlignedData));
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
      series: [{ label: 'x, m' }, ...paths.map((_, i) => ({ label: paths.length === 1 ? 'path y, m' : `attempt ${i + 1}, y m`, stroke: i === paths.length - 1 ? COLORS.driver : PALETTE[(i % (PALETTE.length - 1)) + 1], width: 2, spanGaps: true }))],
      plugins: [drawCourse],
      legend: { live: true },
    },
    data,
    240,
  );
}

export { COLORS };
