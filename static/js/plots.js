// Five live uPlot charts fed from the session's sample stream. The stream
// may carry 1 kHz; the charts keep one point every ~5 ms over the window.
// Each chart's legend names its colours and shows the values under the
// cursor (the newest ones when the cursor is elsewhere).

import { fmt, loadcellTorqueOzIn, OZ_IN } from "./units.js";

const PLOT_STEP_S = 0.005;
const COLOURS = { ref: "#9aa4b2", meas: "#1f6feb", true: "#e8590c", u: "#2f9e44", brake: "#ae3ec9", lc: "#c92a2a" };

/**
 * What each chart shows, per rig: series are [label, colour, column(s) read, value(sample row, loop)]. A chart's
 * unit is its columns' as GET /rigs serves them (chartUnit); `display` names the unit of a chart that converts
 * its column for display (the load cell's force, drawn as the torque on its arm in oz-in: units.js).
 */
export const CHART_SETS = {
  fractional: [
    { id: "angle", title: "Angle", series: [
      ["reference", COLOURS.ref, ["reference"], (s, loop) => (loop === "position" ? s.reference : null)],
      ["encoder (measured)", COLOURS.meas, ["position"], (s) => s.position],
      ["true θ (model)", COLOURS.true, ["theta"], (s) => s.theta]] },
    { id: "speed", title: "Speed", series: [
      ["reference", COLOURS.ref, ["reference"], (s, loop) => (loop === "velocity" ? s.reference : null)],
      ["measured", COLOURS.meas, ["velocity"], (s) => s.velocity],
      ["true ω (model)", COLOURS.true, ["omega"], (s) => s.omega]] },
    { id: "control", title: "Control voltage", series: [["u", COLOURS.u, ["control"], (s) => s.control]] },
    { id: "brake", title: "Brake torque", series: [
      ["brake", COLOURS.brake, ["brake_torque"], (s) => s.brake_torque]] },
    { id: "loadcell", title: "Load cell (as torque)", display: OZ_IN, series: [
      ["load cell", COLOURS.lc, ["loadcell_force"],
        (s, _loop, plots) => (s.loadcell_force === undefined || plots.loadcellArmM === null ? null
          : loadcellTorqueOzIn(s.loadcell_force, plots.loadcellArmM))]] },
  ],
  dynamic: [
    { id: "angle", title: "Angle", series: [["shaft", COLOURS.meas, ["position"], (s) => s.position]] },
    { id: "speed", title: "Speed", series: [
      ["trajectory", COLOURS.ref, ["trajectory_velocity"], (s) => s.trajectory_velocity],
      ["measured", COLOURS.meas, ["measured_velocity"], (s) => s.measured_velocity],
      ["true (model)", COLOURS.true, ["velocity"], (s) => s.velocity]] },
    { id: "control", title: "Armature voltages", series: [
      ["drive", COLOURS.u, ["drive_voltage"], (s) => s.drive_voltage],
      ["load", COLOURS.brake, ["load_voltage"], (s) => s.load_voltage]] },
    { id: "torque", title: "Machine torques", series: [
      ["drive", COLOURS.u, ["drive_torque"], (s) => s.drive_torque],
      ["load", COLOURS.brake, ["load_torque"], (s) => s.load_torque]] },
    { id: "transducer", title: "Torque transducer", series: [
      ["transducer", COLOURS.lc, ["transducer_torque"], (s) => s.transducer_torque]] },
    // Where the backlash is: the drive's angle ahead of the load's (zero for a load without backlash).
    { id: "gap", title: "Backlash: drive − load angle", series: [
      ["θd − θL", COLOURS.meas, ["gap"], (s) => s.gap]] },
  ],
};
export const CHARTS = CHART_SETS.fractional;

/**
 * A chart's unit: the one GET /rigs gives its columns (RigPublic.column_units). A column whose unit is the
 * loop's ("loop unit": the reference) is left out — it is drawn only on the chart whose unit the loop has.
 */
export function chartUnit(chart, columnUnits = {}) {
  if (chart.display) return chart.display;
  const units = new Set(chart.series.flatMap(([, , columns]) => columns.map((c) => columnUnits[c]))
    .filter((unit) => unit && !unit.includes("loop unit")));
  return [...units].join(", ");
}

/**
 * The y-range of a chart from its data's [lo, hi]. A constant reads as its value (0 to twice it, not
 * ±1 around it); a nearly constant trace is not blown up to fill the chart with its noise (the span
 * is at least a tenth of its size), so tick labels stay short.
 */
export function yRange(lo, hi) {
  if (lo === null || hi === null || !Number.isFinite(lo) || !Number.isFinite(hi)) return [-1, 1];
  const size = Math.max(Math.abs(lo), Math.abs(hi));
  if (size === 0) return [-1, 1];
  if (hi - lo <= 1e-9 * size) return lo > 0 ? [0, 2 * hi] : [2 * lo, 0];
  const span = Math.max(hi - lo, 0.1 * size);
  const mid = (lo + hi) / 2;
  const pad = 0.08 * span;
  return [Math.min(lo, mid - span / 2) - pad, Math.max(hi, mid + span / 2) + pad];
}

/** Width of a y axis that fits its longest tick label (uPlot's fixed 50 px cut "10.025" to ".0.025"). */
function axisWidth(u, values, axisIdx, cycleNum) {
  const axis = u.axes[axisIdx];
  if (cycleNum > 1) return axis._size;
  let width = axis.ticks.size + axis.gap + 6;
  const longest = (values ?? []).reduce((a, v) => (String(v).length > a.length ? String(v) : a), "");
  if (longest) {
    u.ctx.font = axis.font[0];
    width += u.ctx.measureText(longest).width / devicePixelRatio;
  }
  return Math.ceil(width);
}

class Ring {
  constructor(capacity, width) {
    this.capacity = capacity;
    this.cols = Array.from({ length: width }, () => new Float64Array(capacity));
    this.length = 0;
    this.head = 0;
  }

  push(values) {
    const i = (this.head + this.length) % this.capacity;
    values.forEach((v, c) => { this.cols[c][i] = v ?? NaN; });
    if (this.length < this.capacity) this.length += 1;
    else this.head = (this.head + 1) % this.capacity;
  }

  /** Oldest-first arrays; gaps (NaN) become null so uPlot breaks the line. */
  arrays() {
    return this.cols.map((col) => {
      const out = new Array(this.length);
      for (let k = 0; k < this.length; k++) {
        const v = col[(this.head + k) % this.capacity];
        out[k] = Number.isNaN(v) ? null : v;
      }
      return out;
    });
  }

  clear() { this.length = 0; this.head = 0; }

  last(col) { return this.length ? this.cols[col][(this.head + this.length - 1) % this.capacity] : undefined; }
}

export class LivePlots {
  /** `rigs`: GET /rigs' entries by rig name, whose column units the charts show. */
  constructor(container, uPlot, rigs = {}) {
    this.container = container;
    this.uPlot = uPlot;
    this.rigs = rigs;
    this.windowS = 10;
    this.loop = "velocity";
    /** The session's rig.loadcell.arm_m: the load cell's force is drawn as the torque on this arm. */
    this.loadcellArmM = null;
    this.rig = "fractional";
    this.key = "fractional|";
    this.set = CHART_SETS.fractional;
    this.stride = 1;
    this.rings = new Map();
    this.charts = new Map();
    this.latest = null;
    this.points = 0;
    this.dirty = false;
    // The container, and each chart's head: a legend that wraps to more lines (a phone) leaves the chart
    // less height, and a chart sized before it wrapped would lose its time axis under the box's edge.
    this.resizer = new ResizeObserver(() => this.resize());
    this.build();
    this.resizer.observe(container);
    const frame = () => {
      if (this.dirty) this.draw();
      requestAnimationFrame(frame);
    };
    requestAnimationFrame(frame);
  }

  /** The columns the charts read (ask the stream for these only). */
  columns() {
    return ["t", ...new Set(this.set.flatMap((c) => c.series.flatMap((s) => s[2])))];
  }

  /**
   * Show the charts of ``rig`` (rebuilt only if it changed), without the traces of ``unmeasured``
   * columns (a hardware rig's true θ and ω: NaN in its samples) and the charts left with none.
   */
  configure(rig, unmeasured = []) {
    const key = `${rig}|${[...unmeasured].sort().join(",")}`;
    if (key === this.key || !CHART_SETS[rig]) return;
    this.key = key;
    this.rig = rig;
    const gone = new Set(unmeasured);
    this.set = CHART_SETS[rig]
      .map((chart) => ({ ...chart, series: chart.series.filter(([, , cols]) => !cols.every((c) => gone.has(c))) }))
      .filter((chart) => chart.series.length > 0);
    this.build();
  }

  build() {
    this.container.replaceChildren();
    this.charts.clear();
    const columnUnits = this.rigs[this.rig]?.column_units ?? {};
    const seconds = columnUnits.t;
    for (const chart of this.set) {
      const box = document.createElement("div");
      box.className = "plot";
      box.dataset.chart = chart.id;
      // A head line: the chart's title on the left, its legend on the right; the chart under it.
      const head = document.createElement("div");
      head.className = "plot-head";
      const title = document.createElement("span");
      title.className = "title";
      const unit = chartUnit(chart, columnUnits);
      title.textContent = `${chart.title} [${unit}]`;
      head.append(title);
      box.append(head);
      this.container.append(box);
      const opts = {
        width: 400, height: 100,
        legend: { show: true, live: true },
        cursor: { sync: { key: "bench" }, drag: { x: false, y: false } },
        scales: { x: { time: false }, y: { range: (u, lo, hi) => yRange(lo, hi) } },
        axes: [{ size: 24, values: (u, ticks) => ticks.map((t) => `${+t.toFixed(2)} ${seconds}`) }, { size: axisWidth, space: 16 }],  // 16 px a tick: a 90 px chart still gets 3–4 numbers
        series: [
          { label: "t", value: (u, v) => (v == null ? "—" : `${v.toFixed(3)} ${seconds}`) },
          ...chart.series.map(([label, stroke]) => ({
            label, stroke, width: 1.25, spanGaps: false,
            value: (u, v) => (v == null ? "—" : `${fmt(v, 3)} ${unit}`),
          })),
        ],
      };
      const plot = new this.uPlot(opts, [[], ...chart.series.map(() => [])], box);
      head.append(plot.root.querySelector(".u-legend"));
      this.charts.set(chart.id, { chart, box, head, plot });
      this.resizer.observe(head);
    }
    this.reset();
    this.resize();
  }

  /** A new session, a reset or a new sample period: start the traces afresh. */
  reset(samplePeriodS = this.samplePeriodS ?? 1e-3) {
    this.stride = Math.max(1, Math.round(PLOT_STEP_S / samplePeriodS));
    const capacity = Math.ceil((this.windowS * 1.05) / (samplePeriodS * this.stride)) + 2;
    for (const chart of this.set) this.rings.set(chart.id, new Ring(capacity, chart.series.length + 1));
    this.samplePeriodS = samplePeriodS;
    this.lastT = undefined;
    this.points = 0;
    this.dirty = true;
  }

  clear() {
    for (const ring of this.rings.values()) ring.clear();
    this.dirty = true;
  }

  setWindow(seconds) {
    this.windowS = seconds;
    this.reset(this.samplePeriodS);
  }

  /**
   * Add a stream frame: `columns` of equal length, `start` the first sample's index. `gap` samples
   * were skipped before it (a slow client): the lines break there instead of joining across.
   */
  add(start, data, gap = 0) {
    const t = data.t;
    if (!t || t.length === 0) return;
    const names = Object.keys(data);
    if (gap > 0 && this.lastT !== undefined && t[0] > this.lastT) {
      for (const chart of this.set) {
        this.rings.get(chart.id).push([(this.lastT + t[0]) / 2, ...chart.series.map(() => null)]);
      }
    }
    for (let k = 0; k < t.length; k++) {
      // A reset restarts the rig's time (the sample index goes on): start the traces afresh.
      if (this.lastT !== undefined && t[k] < this.lastT - 1e-9) this.clear();
      this.lastT = t[k];
      if ((start + k) % this.stride !== 0) continue;
      const row = {};
      for (const name of names) row[name] = data[name][k];
      for (const chart of this.set) {
        this.rings.get(chart.id).push([row.t, ...chart.series.map(([, , , value]) => value(row, this.loop, this))]);
      }
      this.points += 1;
    }
    const last = {};
    for (const name of names) last[name] = data[name][t.length - 1];
    this.latest = last;
    this.dirty = true;
  }

  draw() {
    this.dirty = false;
    for (const { chart, plot } of this.charts.values()) {
      const arrays = this.rings.get(chart.id).arrays();
      const x = arrays[0];
      plot.setData(arrays);
      if (x.length > 0) {
        const end = Math.max(x[x.length - 1], this.windowS);
        plot.setScale("x", { min: end - this.windowS, max: end });
        // Not hovering: the legend shows the newest values.
        if (!(plot.cursor.left >= 0)) plot.setLegend({ idx: x.length - 1 });
      }
    }
  }

  /** Seconds of rig time the charts hold now (the tests read it). */
  spanS() {
    const ring = this.rings.get(this.set[0].id);
    if (!ring || ring.length < 2) return 0;
    return ring.last(0) - ring.cols[0][ring.head];
  }

  resize() {
    for (const { box, head, plot } of this.charts.values()) {
      const w = Math.max(box.clientWidth, 200);
      const h = Math.max(box.clientHeight - head.offsetHeight, 70);
      plot.setSize({ width: w, height: h });
    }
  }
}
