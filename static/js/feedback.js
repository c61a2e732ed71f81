// A grade as its reader may see it: the score, what was sent beside each check's measured value
// against what was asked with its sentence, and each graded run plotted
// against the specification's envelope (the grade's plot data) with uPlot.
// What the sheet lets a student see (all, the score only, nothing before the
// deadline) is decided by the server; this draws whatever came.

import { faultBlock } from "./codeeditor.js";
import { el, when } from "./page.js";
import { sentBlock } from "./sent.js";
import { fmt } from "./units.js";

const COLOURS = ["#1f6feb", "#9aa4b2", "#e8590c", "#2f9e44", "#ae3ec9"];
const ENVELOPE = "#c92a2a";

let uPlotModule = null;

/** uPlot, loaded once (null if the server has none: the page then says so instead of drawing). */
export async function loadUPlot() {
  if (uPlotModule === null) {
    try {
      uPlotModule = (await import("/static/vendor/uplot/uPlot.esm.js")).default;
    } catch {
      uPlotModule = false;
    }
  }
  return uPlotModule || null;
}

/** Points as a reader writes them: 5, 7.5, 3.33. */
export const pts = (v) => (v === null || v === undefined ? "—" : String(+Number(v).toFixed(2)));
const pct = (score) => `${(100 * score).toFixed(score === 1 || score === 0 ? 0 : 1)} %`;
const num = (v, unit) => (v === null || v === undefined ? "—" : `${fmt(v, Math.abs(v) >= 100 ? 1 : 3)} ${unit ?? ""}`.trim());

/** What a check asked, in words: "≤ 10 %", "≥ 0.05 V·s/rad", "1.52 ± 0.08". */
export function asked(check) {
  if (check.asked) return check.asked;  // said in words by the server: a truth the student has to find
  const unit = check.unit ?? "";
  if (check.target !== null && check.target !== undefined && check.low !== null && check.high !== null
      && check.low !== undefined && check.high !== undefined) {
    return `${num(check.target, unit)} (${fmt(check.low, 3)} … ${fmt(check.high, 3)})`;
  }
  if (check.high !== null && check.high !== undefined && (check.low === null || check.low === undefined)) {
    return `≤ ${num(check.high, unit)}`;
  }
  if (check.low !== null && check.low !== undefined && (check.high === null || check.high === undefined)) {
    return `≥ ${num(check.low, unit)}`;
  }
  if (check.low !== null && check.low !== undefined) return `${fmt(check.low, 3)} … ${num(check.high, unit)}`;
  return check.target === null || check.target === undefined ? "—" : num(check.target, unit);
}

/** The status line of a submission: queued, running, graded with its score, or our error. */
export function statusLine(sub) {
  const attempt = sub.attempt ? `Attempt ${sub.attempt}` : "Submission";
  const at = sub.created_at ? ` · submitted ${when(sub.created_at)}` : "";
  if (sub.status === "queued" || sub.status === "running") return `${attempt}: ${sub.status}…${at}`;
  if (sub.status === "error") {
    const e = sub.error ?? {};
    if (e.code === "submission_format") {
      // Not an attempt: "Attempt 1: … no attempt spent" would contradict itself.
      return `Not graded — no attempt spent. ${e.message ?? ""}${e.field ? ` (${e.field})` : ""}${at}`;
    }
    return `${attempt}: the grader failed on our side, not yours — ${e.message ?? "no reason given"}. ` +
      "Your instructor can regrade it.";
  }
  if (sub.score === undefined || sub.score === null) {
    const after = sub.feedback_after ?? sub.deadline;
    return `${attempt}: graded. The sheet shows this task's feedback ${after ? `after the deadline, ${when(after)}` : "later"}.${at}`;
  }
  const override = sub.override ? ` (overridden by ${sub.override.by ?? "the instructor"}: ${sub.override.reason})` : "";
  return `${attempt}: ${pts(sub.points)} of ${pts(sub.max_points)} points, ${pct(sub.score)}${override}${at}`;
}

/**
 * What the check measured; a check against a value the student must find keeps its measure back (the error
 * in K would give K away) and says so, rather than a bare "—" beside a pass.
 */
function measured(check) {
  if ((check.value === null || check.value === undefined) && check.asked) {
    return el("td", { class: "num withheld", text: "kept back",
      title: "The number would give away your rig's own value; the mark says whether you are within it." });
  }
  return el("td", { class: "num", text: num(check.value, check.unit) });
}

function checksTable(checks) {
  const body = checks.map((c) => el("tr", { class: c.passed ? "pass" : "fail" },
    el("td", { text: c.passed ? "✓" : "✗", class: "mark", "aria-label": c.passed ? "passed" : "failed" }),
    el("td", {}, el("strong", { text: c.name }), c.scenario ? el("small", { text: ` · ${c.scenario}` }) : null),
    measured(c),
    el("td", { class: "num", text: asked(c) }),
    el("td", { class: "num", text: `${pts(c.points)} / ${pts(c.max_points)}` }),
    el("td", { text: c.feedback ?? "" })));
  return el("table", { class: "checks" },
    el("thead", {}, el("tr", {}, ...["", "Check", "Measured", "Asked", "Points", "Feedback"].map((h) => el("th", { text: h })))),
    el("tbody", {}, ...body));
}

/** One graded run against its envelope: the response, the reference, the bounds it must keep to. */
export function drawRun(container, plot, uPlot, units = {}, width = 520) {
  const names = Object.keys(plot.series ?? {});
  const env = plot.envelope ?? {};
  const envNames = Object.keys(env);
  const signal = names[0];
  const unit = units[signal] ?? "";
  const box = el("figure", { class: "run-plot", "data-scenario": plot.scenario },
    el("figcaption", { text: `${plot.scenario}${plot.hidden ? " (a run you did not see)" : ""} — ${signal}${unit ? ` [${unit}]` : ""}` }));
  container.append(box);
  const series = [
    { label: "t", value: (u, v) => (v == null ? "—" : `${v.toFixed(3)} s`) },
    ...names.map((n, i) => ({ label: n, stroke: COLOURS[i % COLOURS.length], width: i === 0 ? 1.5 : 1,
      dash: n === "reference" ? [4, 3] : undefined, value: (u, v) => (v == null ? "—" : `${fmt(v, 3)} ${unit}`) })),
    ...envNames.map((n) => ({ label: `envelope (${n})`, stroke: ENVELOPE, width: 1, dash: [6, 4], spanGaps: false,
      value: (u, v) => (v == null ? "—" : `${fmt(v, 3)} ${unit}`) })),
  ];
  const data = [plot.t, ...names.map((n) => plot.series[n]), ...envNames.map((n) => env[n])];
  if (!uPlot) {
    box.append(el("p", { class: "plot-error", text: "The plot cannot be drawn: uPlot is not installed on the server." }));
    return null;
  }
  // The two charts of one run share a cursor: the control voltage under the response shows saturation.
  const sync = { key: `run-${plot.scenario}-${Math.random().toString(36).slice(2)}` };
  const chart = new uPlot({
    width, height: 200,
    legend: { show: true, live: true },
    cursor: { drag: { x: false, y: false }, sync },
    scales: { x: { time: false } },
    axes: [{ values: (u, ticks) => ticks.map((t) => `${+t.toFixed(2)} s`) }, { size: 56 }],
    series,
  }, data, box);
  if (plot.control?.length) {
    const volts = el("div", { class: "run-control" });
    box.append(volts);
    new uPlot({
      width, height: 110,
      legend: { show: true, live: true },
      cursor: { drag: { x: false, y: false }, sync },
      scales: { x: { time: false } },
      axes: [{ values: (u, ticks) => ticks.map((t) => `${+t.toFixed(2)} s`) }, { size: 56 }],
      series: [{ label: "t", value: (u, v) => (v == null ? "—" : `${v.toFixed(3)} s`) },
        { label: "control voltage u", stroke: "#2ca02c", width: 1.25, value: (u, v) => (v == null ? "—" : `${fmt(v, 3)} V`) }],
    }, [plot.t, plot.control], volts);
  }
  return chart;
}

/**
 * Render a submission (GET /submissions/{id}) into `container`: status, checks, plots.
 * `units` maps a plotted column to its unit (the rig's units).
 */
export async function renderSubmission(container, sub, units = {}) {
  container.replaceChildren();
  container.dataset.status = sub.status;
  container.append(el("p", { class: `sub-status ${sub.status}`, text: statusLine(sub) }));
  // What was sent beside what the grader measured: "Measured 25.1 %" reads with the K = 1.2 behind it.
  const sent = sentBlock(sub.answer);
  const checks = sub.checks && sub.checks.length ? checksTable(sub.checks) : null;
  if (sent || checks) container.append(el("div", { class: "sub-body" }, sent, checks));
  const code = faultBlock(sub.fault, sub.output);
  if (code) container.append(code);
  const plots = sub.plots ?? [];
  if (plots.length) {
    const uPlot = await loadUPlot();
    const area = el("div", { class: "run-plots" });
    container.append(area);
    const width = Math.max(320, Math.min(680, (container.clientWidth || 560) - 12));
    for (const plot of plots) drawRun(area, plot, uPlot, units, width);
  }
  if (sub.override) {
    container.append(el("p", { class: "hint", text: `Grade set to ${pts(sub.override.points)} points by ` +
      `${sub.override.by ?? "the instructor"}: “${sub.override.reason}”.` }));
  }
  if (sub.trail?.length) container.append(trailList(sub.trail));
}

/** The grade trail (instructors only get one): each override and regrade, the points before and after. */
function trailList(trail) {
  return el("details", { class: "trail", open: true }, el("summary", { text: `Grade trail (${trail.length})` }),
    el("ol", {}, ...trail.map((e) => el("li", { "data-kind": e.kind },
      `${when(e.at)} · ${e.kind === "regrade" ? "regraded" : "overridden"} by ${e.by ?? "—"}: ` +
      `${pts(e.old_points)} → ${e.new_points === null && e.kind === "regrade" ? "grading…" : pts(e.new_points)} points`,
      e.reason ? el("small", { text: ` — “${e.reason}”` }) : null))));
}
