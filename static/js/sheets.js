// The instructor's lab sheets: the course's sheets and where each is
// published; an editor (start from a built-in or a file) whose errors are
// shown at their lines; a preview as a chosen student sees the sheet; publish
// with a deadline; regrade everything after a fix.

import { ApiError, describe, get, post, put } from "./api.js";
import { $, el, showMessage, when } from "./page.js";
import { answerForm } from "./answerform.js";
import { sheetEditor } from "./sheeteditor.js";
import { runAudit } from "./audit.js";
import { renderSheet, specBox } from "./sheetview.js";

const TEMPLATE = `---
id: my_lab
title: My lab
version: 1
rig: fractional
seed: 1
fixes:
  rig.sample_period_s: 0.001
  controller.kind: open_loop
randomise:
  rig.motor.gain_rad_s_per_v: {relative: 0.1}
tasks:
  - id: gain
    title: The motor's gain from a voltage step
    points: 10
    attempts: 3
    feedback: immediately
    submit:
      answer:
        K: {type: number, unit: (rad/s)/V, label: Motor gain K}
    checks:
      - {name: K, metric: answer_relative_error_pct, args: {field: K, truth: motor_gain}, at_most: 3, points: 10,
         label: Error in K}
---
# My lab

Step the amplifier's voltage and find your motor's gain K.
`;

const state = { user: null, labs: [], current: null, issues: [], students: [], editor: null };
export const sheetsState = state;

/**
 * A sheet's problems from its 422: the envelope's list if it has one, else its message's
 * "line N: field: text" parts ("The lab sheet has 2 problem(s): line 3: id: …; line 9: tasks[0].points: …").
 */
export function issuesOf(error) {
  const d = error.detail ?? {};
  const list = d.issues ?? d.details;
  if (Array.isArray(list)) return list.map((i) => ({ line: i.line ?? null, field: i.field ?? "", message: i.message ?? String(i) }));
  const text = String(error.message);
  const found = [...text.matchAll(/line (\d+): ([^:]+): (.*?)(?=; line \d+: |$)/gs)]
    .map((m) => ({ line: Number(m[1]), field: m[2], message: m[3] }));
  return found.length ? found : [{ line: null, field: error.field ?? "", message: text }];
}

function showIssues(issues) {
  state.issues = issues;
  $("issues").replaceChildren(...issues.map((i) => el("li", {},
    i.line ? el("a", { href: "#", text: `line ${i.line}`, onclick: (e) => { e.preventDefault(); state.editor.goTo(i.line); } }) : "",
    `${i.line ? ": " : ""}${i.field ? `${i.field}: ` : ""}${i.message}`)));
  state.editor.mark(issues);
}

function sourceId() {
  const m = /^id:\s*([^\s#]+)/m.exec(state.editor.text());
  return m ? m[1].replace(/^["']|["']$/g, "") : null;
}

async function validate() {
  const source = state.editor.text();
  try {
    const result = await post("/labs/validate", { source });
    showIssues([]);
    $("save-state").textContent = `Valid: ${result.title ?? result.id ?? "the sheet"} (${result.tasks?.length ?? "?"} tasks).`;
    return true;
  } catch (error) {
    if (error instanceof ApiError && error.status === 422) {
      const issues = issuesOf(error);
      showIssues(issues);
      $("save-state").textContent = `${issues.length} problem${issues.length === 1 ? "" : "s"}: see the marked lines.`;
      return false;
    }
    showMessage(describe(error));
    return false;
  }
}

async function save() {
  const source = state.editor.text();
  const id = sourceId();
  const stored = id && state.labs.find((l) => l.id === id);
  const exists = Boolean(stored);
  if (stored?.builtin) {
    $("save-state").textContent = `${id} is a built-in sheet: change its id (line ${
      source.split("\n").findIndex((l) => l.startsWith("id:")) + 1}) to save your copy.`;
    return null;
  }
  try {
    const lab = exists ? await put(`/labs/${encodeURIComponent(id)}`, { source }) : await post("/labs", { source });
    showIssues([]);
    $("save-state").textContent = `Saved ${lab.id}, version ${lab.version}.`;
    await refresh();
    select(lab.id);
    return lab;
  } catch (error) {
    if (error instanceof ApiError && error.status === 422) {
      const issues = issuesOf(error);
      showIssues(issues);
      $("save-state").textContent = `Not saved: ${issues.length} problem${issues.length === 1 ? "" : "s"} (marked).`;
    } else showMessage(describe(error));
    return null;
  }
}

async function loadSource(id) {
  if (!id) {
    state.editor.setText(TEMPLATE);
  } else {
    try {
      const got = await get(`/labs/${encodeURIComponent(id)}/source`);
      state.editor.setText(typeof got === "string" ? got : got.source);
    } catch (error) {
      showMessage(`The sheet's text cannot be loaded: ${describe(error)}`);
      return;
    }
  }
  $("editing").textContent = id ? `(from ${id})` : "(a new sheet)";
  showIssues([]);
  $("save-state").textContent = "";
}

// The variants export of the sheet picked, in the course typed (or the instructor's own).
function exportLink() {
  const link = $("export-variants");
  const course = $("pub-course").value.trim() || state.user?.course;
  if (!state.current || !course) { link.removeAttribute("href"); return; }
  link.href = `/api/v1/courses/${encodeURIComponent(course)}/labs/${encodeURIComponent(state.current)}/variants`;
  link.setAttribute("download", `variants-${state.current}-${course}.json`);
}

function select(id) {
  state.current = id;
  exportLink();
  $("preview-lab").textContent = id ? `(${id})` : "";
  for (const tr of $("sheet-table").querySelectorAll("tr[data-lab]")) tr.classList.toggle("current", tr.dataset.lab === id);
}

async function preview() {
  if (!state.current) return showMessage("Pick a sheet in the table (or save one) first.");
  const student = $("preview-student").value;
  const query = student ? `?student=${encodeURIComponent(student)}` : "";
  try {
    const lab = await get(`/labs/${encodeURIComponent(state.current)}/preview${query}`);
    const box = $("preview-box");
    const sheet = el("div", { class: "sheet" });
    box.replaceChildren(el("p", { class: "hint", text: student ? `As ${student} sees it (their variant):` : "As a student sees it:" }), sheet);
    const rigs = (await get("/rigs")).data;
    await renderSheet(sheet, lab, state.user.course, lab.variant, rigs.find((r) => r.rig === lab.rig));
    // Each task's form as the student gets it, built from its schema; nothing here submits.
    const rig = rigs.find((r) => r.rig === lab.rig);
    for (const t of lab.tasks) {
      const fields = el("div", { class: "task-fields" });
      box.append(el("article", { class: "card task", "data-task": t.id }, el("h3", { text: t.title }),
        el("p", { class: "meta", text: `${t.points} points · ${t.attempts ?? "unlimited"} attempts` +
          `${t.cooldown_s ? ` · ${t.cooldown_s} s between attempts` : ""} · feedback ${t.feedback.replace("_", " ")}` }),
        ...[specBox(t, lab.specs)].filter(Boolean), fields));
      answerForm(fields, t.submission_schema, `p-${t.id}`, rig, null);
      for (const input of fields.querySelectorAll("input, select, textarea, button")) input.disabled = true;
    }
  } catch (error) {
    showMessage(describe(error));
  }
}

async function publish() {
  if (!state.current) return showMessage("Pick a sheet in the table (or save one) first.");
  const local = $("pub-deadline").value;
  const deadline = local ? new Date(local).toISOString() : null;
  const course = $("pub-course").value.trim() || state.user.course;
  try {
    await post(`/labs/${encodeURIComponent(state.current)}/publish`, { course, deadline });
    $("publish-state").textContent = `Published ${state.current} to ${course}, ${deadline ? `deadline ${when(deadline)}` : "no deadline"}.`;
    await refresh();
  } catch (error) {
    showMessage(describe(error));
  }
}

async function redraw() {
  if (!state.current) return showMessage("Pick a sheet in the table (or save one) first.");
  const course = $("pub-course").value.trim() || state.user.course;
  if (!window.confirm(`Draw every variant of ${state.current} in ${course} anew? Only possible before its first submission.`)) return;
  try {
    const r = await post(`/labs/${encodeURIComponent(state.current)}/variants/redraw`, { course });
    const recorded = r.discarded === 1 ? "1 student had opened it" : `${r.discarded} students had opened it`;
    const benches = r.sessions_reset ? `; ${r.sessions_reset} open bench${r.sessions_reset === 1 ? " was" : "es were"} reset onto the new variants` : "";
    $("publish-state").textContent = `Redrew ${course}'s variants of ${state.current}: every student's is new (${recorded}${benches}).`;
  } catch (error) {
    showMessage(describe(error));
  }
}

async function regrade(id) {
  if (!window.confirm(`Regrade every submission of ${id} with its current sheet?`)) return;
  try {
    const r = await post(`/labs/${encodeURIComponent(id)}/regrade`);
    showMessage(`${r.queued} submission${r.queued === 1 ? "" : "s"} of ${id} queued for regrading.`, "info");
  } catch (error) {
    showMessage(describe(error));
  }
}

function renderTable() {
  const head = el("tr", {}, ...["Lab", "Title", "Rig", "Version", "Published", ""].map((h) => el("th", { text: h })));
  const rows = state.labs.map((lab) => {
    const pubs = (lab.publications ?? []).map((p) => `${p.course}${p.deadline ? `, due ${new Date(p.deadline).toLocaleString()}` : ""}`);
    return el("tr", { "data-lab": lab.id, class: lab.id === state.current ? "current" : undefined },
      el("td", {}, el("code", { text: lab.id })), el("td", { text: lab.title }), el("td", { text: lab.rig }),
      el("td", { text: `${lab.version}${lab.builtin ? " (built-in)" : ""}` }),
      el("td", { text: pubs.join("; ") || "not published" }),
      el("td", {},
        el("button", { type: "button", class: "quiet", text: "select", onclick: () => select(lab.id) }),
        el("button", { type: "button", class: "quiet", text: "edit", onclick: async () => { await loadSource(lab.id); select(lab.id); } }),
        el("button", { type: "button", class: "quiet", text: "regrade all", onclick: () => regrade(lab.id) })));
  });
  $("sheet-table").replaceChildren(el("thead", {}, head), el("tbody", {}, ...rows));
  const pick = $("sheet-pick");
  const keep = pick.value;
  pick.replaceChildren(el("option", { value: "", text: "a new sheet" }),
    ...state.labs.map((l) => el("option", { value: l.id, text: `${l.id}${l.builtin ? " (built-in)" : ""}` })));
  pick.value = keep;
}

export async function refresh() {
  state.labs = (await get("/labs")).data;
  renderTable();
}

export function setStudents(students) {
  state.students = students;
  const sel = $("preview-student");
  const keep = sel.value;
  sel.replaceChildren(el("option", { value: "", text: "(any student)" }),
    ...students.map((s) => el("option", { value: s.username, text: s.username })));
  sel.value = keep;
}

export async function initSheets(user) {
  state.user = user;
  $("pub-course").value = user.course ?? "";
  state.editor = await sheetEditor(TEMPLATE);
  $("sheet-pick").addEventListener("change", (e) => loadSource(e.target.value));
  $("sheet-file").addEventListener("change", async (e) => {
    const file = e.target.files[0];
    if (!file) return;
    state.editor.setText(await file.text());
    $("editing").textContent = `(from ${file.name})`;
    showIssues([]);
  });
  $("validate").addEventListener("click", validate);
  $("save").addEventListener("click", save);
  $("preview").addEventListener("click", preview);
  $("publish").addEventListener("click", publish);
  $("audit").addEventListener("click", () => state.current ? runAudit(state.current)
    : showMessage("Pick a sheet in the table (or save one) first."));
  $("redraw").addEventListener("click", redraw);
  $("pub-course").addEventListener("input", exportLink);
  await refresh();
}
