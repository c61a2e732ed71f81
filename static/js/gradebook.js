// The instructor's gradebook: best points per student and task (after
// overrides, which are marked) with each task's average; for one task the
// distribution of its points and each check's average and pass rate; any
// submission with what it sent and its plots, a grade override with its
// reason, and a regrade of it or of its whole task (both kept in the grade
// trail, with the grade they replaced).

import { describe, get, post } from "./api.js";
import { loadUPlot, pts, renderSubmission } from "./feedback.js";
import { $, el, showMessage } from "./page.js";
import { parseNumber } from "./schema.js";
import { fmt } from "./units.js";

const BINS = 10;
/** How long a regrade is waited for before the page shows what there is (the workers may be busy). */
const REGRADE_WAIT_MS = 120_000;
const state = { course: null, book: null, units: {}, chosen: null, subs: new Map(), dist: null, renders: 0 };
export const gradebookState = state;
window.__gradebook = state;

const keyOf = (t) => `${t.lab}/${t.task}`;
const mean = (xs) => (xs.length ? xs.reduce((a, b) => a + b, 0) / xs.length : null);
const subsPath = (student) => `/courses/${encodeURIComponent(state.course)}/students/${encodeURIComponent(student)}/submissions`;

function renderBook() {
  const { tasks, rows } = state.book;
  // Two header rows: each lab over its tasks, then each task with its points.
  const labs = [];
  for (const t of tasks) {
    if (labs.length && labs[labs.length - 1].lab === t.lab) labs[labs.length - 1].n += 1;
    else labs.push({ lab: t.lab, n: 1 });
  }
  const head = [el("tr", {}, el("th", { rowspan: "2", text: "Student" }),
    ...labs.map((l) => el("th", { colspan: String(l.n), class: "lab-head", text: l.lab })),
    el("th", { rowspan: "2", class: "num total", text: "Total" })),
  el("tr", {}, ...tasks.map((t) => el("th", { class: "num", title: `${t.lab} / ${t.task}`, text: `${t.task} (${pts(t.max_points)})` })))];
  const body = rows.map((r) => el("tr", { "data-student": r.student }, el("td", { text: r.student }),
    ...tasks.map((t) => {
      const v = r.points[keyOf(t)];
      const overridden = (r.overridden ?? []).includes(keyOf(t));
      return el("td", { class: `num${v === null || v === undefined ? "" : " cell"}${overridden ? " overridden" : ""}`,
        "data-key": keyOf(t), title: overridden ? "overridden by an instructor" : undefined,
        text: pts(v),
        onclick: v === null || v === undefined ? undefined : () => openSubmissions(r.student, t) });
    }),
    el("td", { class: "num total", text: pts(r.total) })));
  const avg = el("tr", {}, el("td", { text: "Average", title: "over the students graded (how many in brackets)" }), ...tasks.map((t) => {
    const got = rows.map((r) => r.points[keyOf(t)]).filter((v) => v !== null && v !== undefined);
    const m = mean(got);
    return el("td", { class: "num", text: m === null ? "—" : `${pts(m)} (${got.length})` });
  }), el("td", { class: "num total", text: pts(mean(rows.map((r) => r.total)) ?? 0) }));
  const table = el("table", { class: "grid", id: "gradebook" }, el("thead", {}, ...head), el("tbody", {}, ...body), el("tfoot", {}, avg));
  $("gradebook-box").replaceChildren(rows.length ? el("div", { class: "scroll-x" }, table) : el("p", { class: "hint", text: "No students in the course yet." }));
  const sel = $("dist-task");
  const keep = sel.value;
  sel.replaceChildren(...tasks.map((t) => el("option", { value: keyOf(t), text: `${t.lab} / ${t.task}` })));
  if (keep && tasks.some((t) => keyOf(t) === keep)) sel.value = keep;
}

/** The newest graded submission of each student for the task, for its checks (fetched per student). */
/** By when they were filed: a submission that spent no attempt (a format error, our failure) has no number. */
const newestFirst = (a, b) => new Date(b.created_at) - new Date(a.created_at);

async function latestGraded(task) {
  const out = [];
  for (const r of state.book.rows) {
    if (r.points[keyOf(task)] === null || r.points[keyOf(task)] === undefined) continue;
    const subs = await studentSubs(r.student);
    const mine = subs.filter((s) => s.lab === task.lab && s.task === task.task && s.status === "graded");
    mine.sort(newestFirst);
    if (mine.length) out.push(mine[0]);
  }
  return out;
}

async function studentSubs(student) {
  if (!state.subs.has(student)) state.subs.set(student, (await get(subsPath(student))).data);
  return state.subs.get(student);
}

/** The task's distribution of best points (a bar chart) and each check's average and pass rate. */
async function renderTask() {
  const key = $("dist-task").value;
  const task = state.book.tasks.find((t) => keyOf(t) === key);
  if (!task) return;
  // A render started before a newer one (a task picked, then an override refreshing the book) must not
  // write its older submissions over the newer table: only the latest render draws.
  const mine = ++state.renders;
  const got = state.book.rows.map((r) => r.points[key]).filter((v) => v !== null && v !== undefined);
  const width = task.max_points / BINS;
  const counts = Array(BINS).fill(0);
  for (const p of got) counts[Math.min(BINS - 1, Math.floor(p / width))] += 1;
  const x = counts.map((_, i) => (i + 0.5) * width);
  const uPlot = await loadUPlot();
  if (mine !== state.renders) return;
  const box = $("dist-plot");
  box.replaceChildren(el("p", { class: "hint", text: `${got.length} graded of ${state.book.rows.length} students; ` +
    `average ${got.length ? pts(mean(got)) : "—"} of ${pts(task.max_points)} points.` }));
  state.dist = { task: key, counts };
  if (uPlot) {
    new uPlot({
      width: Math.max(300, Math.min(520, box.clientWidth || 480)), height: 170,
      legend: { show: false },
      scales: { x: { time: false, range: [0, task.max_points] }, y: { range: [0, Math.max(1, ...counts) + 0.5] } },
      axes: [{ label: "points", size: 36 }, { label: "students", size: 40, incrs: [1, 2, 5, 10, 20, 50] }],
      series: [{}, { label: "students", fill: "#1f6feb55", stroke: "#1f6feb", paths: uPlot.paths.bars({ size: [0.9, 100] }),
        points: { show: false } }],
    }, [x, counts], box);
  }
  const graded = await latestGraded(task);
  if (mine !== state.renders) return;
  const byCheck = new Map();
  for (const sub of graded) {
    for (const c of sub.checks ?? []) {
      const name = c.scenario ? `${c.name} · ${c.scenario}` : c.name;
      if (!byCheck.has(name)) byCheck.set(name, { points: [], passed: 0, max: c.max_points, values: [] });
      const b = byCheck.get(name);
      b.points.push(c.points);
      if (c.passed) b.passed += 1;
      if (c.value !== null && c.value !== undefined) b.values.push(c.value);
    }
  }
  $("check-table").replaceChildren(
    el("thead", {}, el("tr", {}, ...["Check", "Average points", "Passed", "Average measured"].map((h) => el("th", { text: h })))),
    el("tbody", {}, ...[...byCheck].map(([name, b]) => el("tr", {}, el("td", { text: name }),
      el("td", { class: "num", text: `${pts(mean(b.points))} / ${pts(b.max)}` }),
      el("td", { class: "num", text: `${b.passed} of ${b.points.length}` }),
      el("td", { class: "num", text: b.values.length ? fmt(mean(b.values), 3) : "—" })))));
}

async function openSubmissions(student, task, chosen = null) {
  state.subs.delete(student);
  const subs = (await studentSubs(student)).filter((s) => s.lab === task.lab && s.task === task.task);
  subs.sort(newestFirst);
  $("sub-who").textContent = `${student} · ${task.lab} / ${task.task}`;
  // The per-check table follows the task looked at, so an override here refreshes the table it changes.
  if ($("dist-task").value !== keyOf(task) && state.book.tasks.some((t) => keyOf(t) === keyOf(task))) {
    $("dist-task").value = keyOf(task);
    renderTask().catch((e) => showMessage(describe(e)));
  }
  const list = $("sub-list");
  list.replaceChildren(...subs.map((s) => el("option", { value: s.id,
    text: `${s.attempt ? `Attempt ${s.attempt}` : "No attempt spent"} · ${s.status}${s.score !== null && s.score !== undefined ? ` · ${pts(s.points)} points` : ""}` })));
  list.hidden = subs.length === 0;
  if (subs.length) await showSubmission(chosen ?? subs[0].id);
}

async function showSubmission(id) {
  const sub = await get(`/submissions/${encodeURIComponent(id)}`);
  state.chosen = sub;
  $("sub-list").value = id;
  await renderSubmission($("sub-box"), sub, state.units);
  $("override-form").hidden = sub.status !== "graded";
  $("ov-points").value = sub.points ?? "";
  // A grade, or our own failure, can be graded again; a format error spent no attempt and stays one.
  $("regrade-one").hidden = !(sub.status === "graded" || (sub.status === "error" && sub.error?.code !== "submission_format"));
}

/** Wait for `ids` to be graded again (the queue's workers), then show the book and the submission anew. */
async function afterRegrade(ids, student, task, chosen) {
  const until = Date.now() + REGRADE_WAIT_MS;
  const pending = new Set(ids);
  while (pending.size && Date.now() < until) {
    for (const id of [...pending]) {
      const sub = await get(`/submissions/${encodeURIComponent(id)}`);
      if (sub.status === "graded" || sub.status === "error") pending.delete(id);
    }
    if (pending.size) await new Promise((r) => setTimeout(r, 500));
  }
  await refreshGradebook();
  if (student) await openSubmissions(student, task, chosen);
  return pending.size;
}

async function regradeOne() {
  const sub = state.chosen;
  if (!sub) return;
  try {
    await post(`/submissions/${encodeURIComponent(sub.id)}/regrade`, {});
    showMessage(`${sub.student}'s attempt ${sub.attempt} is being graded again; its old grade stays in the trail.`, "info");
    const left = await afterRegrade([sub.id], sub.student, { lab: sub.lab, task: sub.task }, sub.id);
    if (!left) showMessage(`${sub.student}'s attempt ${sub.attempt} is graded again.`, "info");
  } catch (error) {
    showMessage(describe(error));
  }
}

async function regradeTask() {
  const task = state.book.tasks.find((t) => keyOf(t) === $("dist-task").value);
  if (!task) return;
  if (!window.confirm(`Grade every submission to ${task.lab} / ${task.task} again with its sheet as it is now? ` +
    "The new grades replace the old ones and any overrides; the grade trail keeps them.")) return;
  try {
    const path = `/courses/${encodeURIComponent(state.course)}/labs/${encodeURIComponent(task.lab)}/tasks/${encodeURIComponent(task.task)}/regrade`;
    const { queued } = await post(path, {});
    showMessage(`${queued} submission(s) to ${task.lab} / ${task.task} queued to be graded again.`, "info");
    const ids = [];
    for (const r of state.book.rows) {
      for (const s of await studentSubs(r.student)) if (s.lab === task.lab && s.task === task.task) ids.push(s.id);
    }
    const sub = state.chosen;
    const same = sub && sub.lab === task.lab && sub.task === task.task;
    await afterRegrade(ids, same ? sub.student : null, task, same ? sub.id : null);
    showMessage(`${queued} submission(s) to ${task.lab} / ${task.task} graded again.`, "info");
  } catch (error) {
    showMessage(describe(error));
  }
}

async function override(event) {
  event.preventDefault();
  const sub = state.chosen;
  const points = parseNumber($("ov-points").value);
  const reason = $("ov-reason").value.trim();
  try {
    await post(`/submissions/${encodeURIComponent(sub.id)}/override`, { points: Number.isFinite(points) ? points : $("ov-points").value, reason });
    showMessage(`Grade of ${sub.student}'s attempt ${sub.attempt} set to ${pts(points)} points: “${reason}”.`, "info");
    $("ov-reason").value = "";
    await refreshGradebook();
    await openSubmissions(sub.student, { lab: sub.lab, task: sub.task }, sub.id);
  } catch (error) {
    showMessage(describe(error));
  }
}

export async function refreshGradebook() {
  state.book = await get(`/courses/${encodeURIComponent(state.course)}/gradebook`);
  state.subs.clear();
  renderBook();
  await renderTask();
}

export async function initGradebook(user, units) {
  state.course = user.course;
  state.units = units;
  $("csv").href = `/api/v1/courses/${encodeURIComponent(user.course)}/gradebook?format=csv`;
  $("csv").setAttribute("download", `gradebook-${user.course}.csv`);
  $("dist-task").addEventListener("change", () => renderTask().catch((e) => showMessage(describe(e))));
  $("sub-list").addEventListener("change", (e) => showSubmission(e.target.value).catch((err) => showMessage(describe(err))));
  $("override-form").addEventListener("submit", override);
  $("regrade-one").addEventListener("click", regradeOne);
  $("regrade-task").addEventListener("click", regradeTask);
}
