// A lab beside the student's rig: the rendered sheet and their variant on
// the left with each task (attempts left, cooldown, deadline, a submit form
// built from the task's schema, the feedback the sheet lets them see), and
// on the right their own rig session for this lab (the sheet's fixed
// settings greyed out), which a task's run can be put on. A form is checked
// by the server's rules before it is sent: a typo costs no attempt.

import { ApiError, describe, get, post } from "./api.js";
import { answerForm } from "./answerform.js";
import { linkLine, loadHardware, rigLabel } from "./booking.js";
import { loadUPlot, renderSubmission } from "./feedback.js";
import { $, el, renderNav, renderWho, requireLogin, showMessage, topBar, when } from "./page.js";
import { RigPanel } from "./rigpanel.js";
import { deadlineOf, renderSheet, specBox } from "./sheetview.js";
import { diffText, runDiff, runName, runTarget } from "./taskrun.js";
import { fmt } from "./units.js";

const POLL_MS = 400;
const FEEDBACK_RULE = {
  immediately: "feedback at once",
  score_only: "score only",
  after_deadline: "feedback after the deadline",
};

const state = { user: null, lab: null, rig: null, panel: null, tasks: new Map() };
window.__lab = state;

const labId = decodeURIComponent(location.pathname.split("/").filter(Boolean)[1] ?? "");
const path = (p) => `/labs/${encodeURIComponent(labId)}${p}`;
const newKey = () => (crypto.randomUUID ? crypto.randomUUID() : `${Date.now()}-${Math.random()}`);

const fixedOf = (lab) => lab.fixed ?? {};

function taskMeta(task) {
  const parts = [`${fmt(task.points, 0)} points`];
  const limit = task.attempts ?? task.attempt_limit;
  if (task.attempts_left !== undefined && task.attempts_left !== null) {
    parts.push(`${task.attempts_left} of ${limit ?? "?"} attempts left`);
  } else if (limit) parts.push(`${limit} attempts`);
  if (task.cooldown_s) parts.push(`${task.cooldown_s} s between attempts`);
  const next = task.next_submission_at;
  if (next && new Date(next) > new Date()) parts.push(`next attempt ${when(next)}`);
  const deadline = task.deadline ?? deadlineOf(state.lab, state.user.course);
  if (deadline) parts.push(`due ${when(deadline)}`);
  if (task.feedback) parts.push(FEEDBACK_RULE[task.feedback] ?? task.feedback);
  return parts.join(" · ");
}

function renderTask(task) {
  const prefix = `t-${task.id}`;
  const fieldsBox = el("div", { class: "task-fields" });
  const submit = el("button", { type: "submit", class: "go", text: "Submit" });
  const note = el("p", { class: "submit-note", "aria-live": "polite" });
  const form = el("form", { class: "task-form", novalidate: true }, fieldsBox, el("div", { class: "submit-row" }, submit, note));
  const feedback = el("div", { class: "feedback", "aria-live": "polite" });
  const history = el("select", { class: "history", "aria-label": "Earlier attempts", hidden: true });
  const meta = el("p", { class: "meta" });
  const run = task.bench ? el("p", { class: "task-run" }) : null;
  const article = el("article", { class: "card task", id: `task-${task.id}`, "data-task": task.id },
    el("h3", { text: task.title }), meta, ...[specBox(task), run].filter(Boolean), form,
    el("div", { class: "feedback-head" }, el("h4", { text: "Feedback" }), history), feedback);
  const entry = { task, article, form, submit, note, feedback, history, meta, run, key: null, submissions: [] };
  entry.answer = answerForm(fieldsBox, task.submission_schema, prefix, state.rig,
    { values: () => state.panel?.values(),
      recordings: () => (state.panel?.sessions ?? []).filter((s) => s.lab === labId || s.id === state.panel.session.id) });
  meta.textContent = taskMeta(task);
  form.addEventListener("submit", (event) => {
    event.preventDefault();
    submitTask(entry);
  });
  // Any edit makes a new submission; a retry of the same one (a lost answer) reuses its key.
  form.addEventListener("input", () => { entry.key = null; });
  form.addEventListener("change", () => { entry.key = null; });
  history.addEventListener("change", () => showSubmission(entry, history.value));
  feedback.append(el("p", { class: "hint", text: "Nothing submitted yet." }));
  state.tasks.set(task.id, entry);
  return article;
}

async function submitTask(entry) {
  // Checked here by the server's own rules (the task's schema, the rig's declarations): a malformed field is
  // marked and nothing is sent, so it spends no attempt and no earlier value is graded in its place.
  const problems = entry.answer.check();
  if (problems.length) {
    entry.note.className = "submit-note bad";
    entry.note.textContent = `Not sent — no attempt spent. ${problems.map((p) => `${p.label}: ${p.why}`).join("; ")}.`;
    return;
  }
  const answer = entry.answer.value();
  entry.key ??= newKey();
  entry.submit.disabled = true;
  entry.note.className = "submit-note";
  entry.note.textContent = "Sending…";
  entry.answer.mark(null);
  try {
    const sub = await post(path(`/tasks/${encodeURIComponent(entry.task.id)}/submissions`), answer,
      { "Idempotency-Key": entry.key });
    entry.key = null;
    entry.note.textContent = `Submitted (attempt ${sub.attempt ?? "?"}): grading…`;
    entry.submissions.unshift(sub);
    renderHistory(entry, sub.id);
    await follow(entry, sub.id);
    await refreshLab();
  } catch (error) {
    // Refused (4xx): the next press is a new submission. Lost on the way (network, 5xx): pressing again
    // resends the same Idempotency-Key, so a submission that did arrive is not filed, or spent, twice.
    if (error instanceof ApiError && error.status < 500) entry.key = null;
    entry.note.className = "submit-note bad";
    if (error instanceof ApiError && error.status === 422) {
      entry.answer.mark(error.field);
      // The field by its label as the form shows it ("Time constant τ: missing"), not its key twice.
      const props = entry.task.submission_schema?.properties ?? {};
      const label = props[error.field]?.title;
      const text = label && error.message.startsWith(`${error.field}:`)
        ? `${label}:${error.message.slice(error.field.length + 1)}` : error.message;
      entry.note.textContent = `Not graded — no attempt spent. ${text}`;
    } else if (error instanceof ApiError && (error.status === 409 || error.status === 429)) {
      // The server's message may already say when ("… try again in 27 s."): say it once.
      const wait = error.retryAfterS && !/try again/i.test(error.message) ? ` Try again in ${error.retryAfterS} s.` : "";
      entry.note.textContent = `${error.message}${wait}`;
    } else {
      entry.note.textContent = describe(error);
    }
  } finally {
    entry.submit.disabled = false;
  }
}

/** Poll a submission until it is graded (or failed), showing each state. */
async function follow(entry, id) {
  for (;;) {
    const sub = await get(`/submissions/${encodeURIComponent(id)}`);
    await renderSubmission(entry.feedback, sub, state.rig?.units ?? {});
    if (sub.status !== "queued" && sub.status !== "running") {
      const format = sub.status === "error" && sub.error?.code === "submission_format";
      entry.note.textContent = format ? "Not graded — no attempt spent: see below."
        : sub.status === "error" ? "The grader failed on this one (our fault)." : "Graded: see the feedback below.";
      if (entry.answer.kind === "code") {
        // The line at fault: a syntax error's (found in the sandbox), or the traceback's last line of theirs.
        const line = sub.fault?.line ?? Number((sub.error?.message ?? "").match(/\(line (\d+)\)/)?.[1]);
        entry.answer.mark(format || sub.fault ? "code" : null, line || null);
      }
      const i = entry.submissions.findIndex((s) => s.id === id);
      if (i >= 0) entry.submissions[i] = sub;
      renderHistory(entry, id);
      return sub;
    }
    await new Promise((r) => setTimeout(r, POLL_MS));
  }
}

/** "Attempt 2 · 80 %", "Attempt 3 · queued"; one that spent no attempt (a format error, our failure) is no number. */
function historyLabel(s) {
  if (s.attempt === null && s.status === "error") {
    return s.error?.code === "submission_format" ? "Not graded · format error, no attempt spent"
      : "Not graded · our error, no attempt spent";
  }
  const how = s.score !== undefined && s.score !== null ? `${(100 * s.score).toFixed(0)} %` : s.status;
  return `Attempt ${s.attempt ?? "?"} · ${how}`;
}

function renderHistory(entry, selected) {
  const subs = entry.submissions;
  entry.history.hidden = subs.length < 2;
  entry.history.replaceChildren(...subs.map((s) => el("option", { value: s.id, text: historyLabel(s) })));
  if (selected) entry.history.value = selected;
}

/** The task's run beside its form: what it runs, whether the rig runs it, and a button to put it there. */
function renderRun(entry) {
  if (!entry.run || !state.panel) return;
  const target = runTarget(entry.task, state.rig, state.lab);
  const diff = runDiff(target, state.panel.values(), state.rig);
  const said = diff.length === 0 ? "your rig runs it ✓"
    : `your rig differs: ${diff.slice(0, 3).map(diffText).join(", ")}${diff.length > 3 ? ` and ${diff.length - 3} more` : ""}`;
  const button = el("button", { type: "button", class: "quiet put-run", text: "put my rig at this run",
    onclick: () => putRun(entry) });
  button.hidden = diff.length === 0;
  entry.run.className = diff.length ? "task-run differs" : "task-run at";
  entry.run.replaceChildren(`The grader runs ${runName(entry.task)}: ${said}. `, button);
}

/** Choosing a task's run: the rig gets the task's reference and load, from rest (the form keeps the student's). */
async function putRun(entry) {
  const target = runTarget(entry.task, state.rig, state.lab);
  const changes = Object.fromEntries(runDiff(target, state.panel.values(), state.rig).map((d) => [d.path, d.run]));
  try {
    await state.panel.applySetup(changes, Math.min(entry.task.bench.duration_s, 60));
    $("rig-task").textContent = `Set for “${entry.task.title}”: ${runName(entry.task)}.`;
  } catch (error) {
    showMessage(`Your rig cannot run this task's run: ${describe(error)}`);
  }
}

async function showSubmission(entry, id) {
  const sub = await get(`/submissions/${encodeURIComponent(id)}`);
  await renderSubmission(entry.feedback, sub, state.rig?.units ?? {});
}

async function loadSubmissions() {
  let subs = [];
  try {
    const course = state.user.course;
    if (!course) return;
    subs = (await get(`/courses/${encodeURIComponent(course)}/students/${encodeURIComponent(state.user.username)}/submissions`)).data;
  } catch (error) {
    if (error.status !== 404) showMessage(describe(error));
    return;
  }
  for (const entry of state.tasks.values()) {
    // Newest first, by when they were filed: one that spent no attempt has no number to sort by.
    entry.submissions = subs.filter((s) => (s.lab ?? s.lab_id) === labId && (s.task ?? s.task_id) === entry.task.id)
      .sort((a, b) => new Date(b.created_at) - new Date(a.created_at));
    if (entry.submissions.length) {
      const newest = entry.submissions[0];
      renderHistory(entry, newest.id);
      // Still being graded (sent from another tab, or just before a reload): followed until it is.
      if (newest.status === "queued" || newest.status === "running") follow(entry, newest.id).catch((e) => showMessage(describe(e)));
      else await showSubmission(entry, newest.id);
    }
  }
}

async function refreshLab() {
  state.lab = await get(path(""));
  for (const task of state.lab.tasks) {
    const entry = state.tasks.get(task.id);
    if (entry) {
      entry.task = task;
      entry.meta.textContent = taskMeta(task);
    }
  }
}

/** The hardware rig the lab is worked on (``?on=ID``), or null: the simulator. */
const chosenHardware = () => Number(new URLSearchParams(location.search).get("on")) || null;

/** The student's session for this lab on the chosen backend: the one they have, else a new one on their variant. */
async function labSession(lab) {
  const hardware = chosenHardware();
  const sessions = (await get("/sessions")).data;
  const mine = sessions.find((s) => s.lab === lab.id && s.owner?.id === state.user.id &&
    (s.hardware?.id ?? null) === hardware);
  if (mine) return get(`/sessions/${encodeURIComponent(mine.id)}`);
  state.newSession = true;
  return post("/sessions", { rig: lab.rig, lab: lab.id, name: lab.title.slice(0, 100),
    ...(hardware ? { hardware } : {}) });
}

/** "On: Simulator / Bench 1 (booked 14:00–14:30)": the lab's rig on the simulator or a booked hardware rig. */
async function renderBackends(lab) {
  const select = $("lab-backend");
  const rigs = (await loadHardware()).filter((r) => r.kind === lab.rig);
  select.append(...rigs.map((r) => el("option", { value: String(r.id), text: rigLabel(r) })));
  select.value = String(chosenHardware() ?? "");
  select.onchange = () => {
    const url = new URL(location.href);
    if (select.value) url.searchParams.set("on", select.value);
    else url.searchParams.delete("on");
    location.assign(url);
  };
  select.closest("p").hidden = rigs.length === 0;
}

/** A hardware session's loop jitter beside its run, refreshed with the session. */
async function refreshLink(sessionId) {
  const s = await get(`/sessions/${encodeURIComponent(sessionId)}`);
  const line = s.hardware ? linkLine(s.link) : "";
  $("link").textContent = line;
  $("link").hidden = !line;
}

async function start() {
  topBar();
  state.user = await requireLogin($("lab"));
  renderNav(state.user);
  renderWho(state.user);
  try {
    state.lab = await get(path(""));
  } catch (error) {
    $("lab-title").textContent = error.status === 404 ? "No such lab" : "The lab cannot be shown";
    showMessage(describe(error));
    return;
  }
  const rigs = (await get("/rigs")).data;
  state.rig = rigs.find((r) => r.rig === state.lab.rig);
  document.title = `DynoLab — ${state.lab.title}`;
  await renderSheet($("sheet"), state.lab, state.user.course, null, state.rig);
  $("tasks").replaceChildren(...state.lab.tasks.map(renderTask));
  const uPlot = await loadUPlot();
  try {
    await renderBackends(state.lab);
    const session = await labSession(state.lab);
    $("rig-name").textContent = session.hardware ? `${session.name} · on ${session.hardware.name}` : session.name;
    if (session.hardware) setInterval(() => refreshLink(session.id).catch(() => {}), 2000);
    $("view-open").href = `/sessions/${encodeURIComponent(session.id)}/view/`;
    $("view-open").hidden = false;
    // A lab session records from its start (the server's rule): say why, and for a graded window, what it needs.
    const graded = state.lab.tasks.some((t) => t.kind === "recording");
    const why = graded ? "A task of this lab grades a window of your recording: this session records from its " +
      "start, and a window is gradable only where Record was on." : "A lab session records from its start, for " +
      "your analysis (its CSV).";
    state.panel = new RigPanel({ status: $("status"), run: $("run"), stop: $("stop"), reset: $("reset"),
      record: $("record"), recordState: $("record-state"), apply: $("apply-state"), form: $("settings"),
      plots: $("plot-area"), recordings: $("recordings") },
    state.rig, session, Object.keys(fixedOf(state.lab)), uPlot, state.lab.randomised ?? [], why);
    state.panel.onRecordings = () => { for (const e of state.tasks.values()) e.answer.refresh(); };
    // The setup forms follow the rig (but for the student's own edits there); each run line says if it runs it.
    state.panel.onSetup = () => {
      for (const e of state.tasks.values()) {
        e.answer.follow();
        // A form that followed the rig holds another answer: not a retry of the one sent with its key.
        if (e.answer.kind === "setup") e.key = null;
        renderRun(e);
      }
    };
    const windowTask = [...state.tasks.values()].find((e) => e.answer.kind === "window");
    if (windowTask) {
      // "Submit this recording window", from the rig's recordings: that recording, chosen in the task's form.
      state.panel.onSubmitWindow = (id) => {
        windowTask.answer.refresh();
        windowTask.answer.fields.recording.value = id;
        windowTask.answer.fields.describe();
        windowTask.article.scrollIntoView({ block: "start" });
        windowTask.answer.fields.start.focus();
      };
    }
    await state.panel.refreshRecordings();
    setInterval(() => { if (document.visibilityState === "visible") state.panel.refreshRecordings().catch(() => {}); }, 3000);
    // The setup forms start from the rig's values (the student tunes there, then submits).
    for (const e of state.tasks.values()) if (e.answer.kind === "setup") e.answer.fields.copyFromRig();
    for (const e of state.tasks.values()) renderRun(e);
    // A new lab rig opens on the first task's run, not on the rig's defaults.
    const first = [...state.tasks.values()].find((e) => e.task.bench);
    if (state.newSession && first) await putRun(first);
  } catch (error) {
    $("status").textContent = `Your rig for this lab cannot be opened: ${describe(error)}`;
    showMessage(describe(error));
  }
  await loadSubmissions();
  // The cooldown's and the deadline's "in 40 s" count down without a reload.
  setInterval(() => { for (const e of state.tasks.values()) e.meta.textContent = taskMeta(e.task); }, 5000);
  state.ready = true;
}

start().catch((error) => showMessage(describe(error)));
