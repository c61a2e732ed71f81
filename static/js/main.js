// The lab bench: log in, pick or open a rig session, set it up, run it, watch
// it (plots + 3D view) and download its recording.

import { describe, get, logIn, patch, post } from "./api.js";
import { SettingsForm } from "./controls.js";
import { LivePlots } from "./plots.js";
import { GROUPS, groupsFromSchema, toPatch } from "./schema.js";
import { SampleStream } from "./stream.js";
import { fmt, loadcellNote, loadcellTorqueOzIn } from "./units.js";

const $ = (id) => document.getElementById(id);
const APPLY_DELAY_MS = 250;

const state = {
  user: null,
  session: null,
  sessions: [],
  stream: null,
  plots: null,
  form: null,
  pending: new Set(),
  timer: null,
  samples: 0,
  rigs: {},
};
const SECTIONS = ["sample_period_s", "controller", "reference", "load", "sensors"];
const setupOf = (session) => Object.fromEntries(SECTIONS.map((k) => [k, session[k]]));
// Read by the browser tests (and handy in the console).
window.__bench = state;

export function showMessage(text, kind = "error") {
  const box = document.createElement("div");
  box.className = `message ${kind === "info" ? "info" : ""}`;
  box.textContent = text;
  const close = document.createElement("button");
  close.type = "button";
  close.textContent = "×";
  close.setAttribute("aria-label", "Dismiss");
  close.onclick = () => box.remove();
  box.append(close);
  $("messages").append(box);
  if (kind === "info") setTimeout(() => box.remove(), 4000);
  else setTimeout(() => box.remove(), 15000);
}

async function guarded(action) {
  try {
    return await action();
  } catch (error) {
    if (error.status === 401) return showLogin("Your login has expired: please log in again.");
    showMessage(describe(error));
    return undefined;
  }
}

function showLogin(reason) {
  state.user = null;
  state.stream?.close();
  $("bench").hidden = true;
  $("who").hidden = true;
  $("session-pick").hidden = true;
  $("login-view").hidden = false;
  if (reason) showMessage(reason, "info");
}

async function showBench(user) {
  state.user = user;
  $("login-view").hidden = true;
  $("bench").hidden = false;
  $("who").hidden = false;
  $("session-pick").hidden = false;
  $("who-name").textContent = `${user.username} (${user.role})`;
  $("unit-note").textContent = loadcellNote();
  await loadRigs();
  await loadPlots();
  await refreshSessions();
  if (state.sessions.length === 0) await newSession();
  else await selectSession(state.sessions[0].id);
}

async function loadPlots() {
  if (state.plots) return;
  try {
    const { default: uPlot } = await import("/static/vendor/uplot/uPlot.esm.js");
    state.plots = new LivePlots($("plot-area"), uPlot);
  } catch (error) {
    const note = document.createElement("p");
    note.className = "plot-error";
    note.textContent = "The plots cannot be drawn: uPlot is not installed on the server (run `npm ci` in the " +
      "repository root). The rig still runs and its recording can be downloaded.";
    $("plot-area").replaceChildren(note);
  }
}

async function loadRigs() {
  const rigs = (await get("/rigs")).data;
  state.rigs = Object.fromEntries(rigs.map((r) => [r.rig, r]));
  for (const option of $("rig-kind").options) {
    const rig = state.rigs[option.value];
    option.disabled = !rig || !rig.available;
    option.title = rig && !rig.available ? rig.reason || "not available on this server" : "";
  }
}

/** The settings form for a rig: hand-made for the fractional rig, from the schema otherwise. */
function formFor(rig) {
  if (state.form && state.form.values.rig === rig) return state.form;
  const groups = rig === "fractional" || !state.rigs[rig] ? GROUPS : groupsFromSchema(state.rigs[rig]);
  state.form = new SettingsForm($("settings"), groups, rig, (sections) => queueApply(sections));
  state.form.onInvalid = (msg) => showMessage(msg);
  return state.form;
}

async function refreshSessions() {
  state.sessions = (await get("/sessions")).data;
  const list = $("session-list");
  list.replaceChildren(...state.sessions.map((s) => {
    const option = document.createElement("option");
    option.value = s.id;
    option.textContent = `${s.rig} · ${s.status} · ${String(s.id).slice(0, 8)}`;
    return option;
  }));
  if (state.session) list.value = state.session.id;
  renderRecordings();
}

async function newSession() {
  const rig = $("rig-kind").value;
  const session = await post("/sessions", { rig });
  await refreshSessions();
  await selectSession(session.id);
  showMessage(`New ${rig} rig session opened.`, "info");
}

function flatten(prefix, value, out) {
  if (value && typeof value === "object" && !Array.isArray(value)) {
    for (const [k, v] of Object.entries(value)) flatten(prefix ? `${prefix}.${k}` : k, v, out);
  } else {
    out[prefix] = value;
  }
  return out;
}

async function selectSession(id) {
  const session = await get(`/sessions/${encodeURIComponent(id)}`);
  state.session = session;
  $("session-list").value = session.id;
  $("rig-kind").value = session.rig;
  const form = formFor(session.rig);
  const setup = flatten("", setupOf(session), {});
  if (form.groups === GROUPS) setup.sample_period_s *= 1e3;  // the hand-made form shows ms
  form.load({ ...setup, rig: session.rig });
  state.plots?.configure(session.rig, session.units);
  state.plots?.reset(session.sample_period_s);
  if (state.plots) state.plots.loop = session.controller?.loop ?? "velocity";
  renderStatus(session);
  openStream(session);
  const view = `/sessions/${encodeURIComponent(session.id)}/view/`;
  $("view").src = view;
  $("view-open").href = view;
}

function openStream(session) {
  state.stream?.close();
  state.samples = 0;
  // Start one plot window back from the newest sample, not at the recording's start.
  const dt = session.sample_period_s;
  const from = Math.max(0, session.samples - Math.ceil((state.plots?.windowS ?? 10) / dt));
  const columns = state.plots ? state.plots.columns().filter((c) => session.columns.includes(c)) : [];
  state.stream = new SampleStream(session.id, columns, {
    samples: (start, data) => {
      state.plots?.add(start, data);
      state.samples = start + (data.t ? data.t.length : 0);
      renderReadout(data);
    },
    status: (frame) => renderStatus({ ...state.session, ...frame }),
    error: (message) => showMessage(message),
  }, from);
}

function renderStatus(session) {
  const status = $("status");
  status.replaceChildren();
  const b = document.createElement("span");
  b.className = "state";
  b.textContent = session.status ?? "unknown";
  status.append("Rig ", b);
  if (session.message) status.append(` — ${session.message}`);
  const running = session.status === "running";
  $("run").disabled = running;
  $("stop").disabled = !running;
}

function renderReadout(data) {
  const last = (name) => (data[name] && data[name].length ? data[name][data[name].length - 1] : undefined);
  const force = last("loadcell_force");
  $("readout").textContent = `t = ${fmt(last("t"), 2)} s · ω = ${fmt(last("velocity"), 2)} rad/s · ` +
    `u = ${fmt(last("control"), 2)} V · load cell ${fmt(force === undefined ? undefined : loadcellTorqueOzIn(force), 2)} oz-in`;
}

function queueApply(sections) {
  for (const s of sections) state.pending.add(s);
  clearTimeout(state.timer);
  $("apply-state").textContent = "…";
  $("apply-state").className = "apply";
  state.timer = setTimeout(applyPending, APPLY_DELAY_MS);
}

async function applyPending() {
  if (!state.session) return;
  const sections = [...state.pending];
  state.pending.clear();
  const body = toPatch(state.form.values, sections, state.form.groups);
  try {
    const session = await patch(`/sessions/${encodeURIComponent(state.session.id)}`, body);
    state.session = session ?? state.session;
    if (sections.includes("sample_period_s")) state.plots?.reset(body.sample_period_s);
    if (body.controller?.loop && state.plots) state.plots.loop = body.controller.loop;
    $("apply-state").textContent = "Applied ✓";
    renderStatus(state.session);
  } catch (error) {
    $("apply-state").textContent = `Not applied: ${describe(error)}`;
    $("apply-state").className = "apply bad";
    showMessage(`Not applied: ${describe(error)}`);
  }
}

async function act(action) {
  await guarded(async () => {
    const session = await patch(`/sessions/${encodeURIComponent(state.session.id)}`, { action });
    state.session = session ?? state.session;
    if (action === "reset") state.plots?.reset(state.session.sample_period_s);
    renderStatus(state.session);
    await refreshSessions();
  });
}

function renderRecordings() {
  const list = $("recordings");
  list.replaceChildren(...state.sessions.map((s) => {
    const li = document.createElement("li");
    const label = document.createElement("span");
    const when = s.created_at ? ` · ${new Date(s.created_at).toLocaleString()}` : "";
    const span = s.samples ? ` · ≈${(s.samples * s.sample_period_s).toFixed(1)} s recorded` : " · empty";
    label.textContent = `${s.name || s.rig} · ${String(s.id).slice(0, 8)}${when}${span}`;
    const link = document.createElement("a");
    link.href = `/api/v1/sessions/${encodeURIComponent(s.id)}/recording.csv`;
    link.textContent = "CSV";
    link.setAttribute("download", "");
    li.append(label, link);
    return li;
  }));
  if (state.sessions.length === 0) list.textContent = "No recordings yet.";
}

function wire() {
  $("login-form").addEventListener("submit", async (event) => {
    event.preventDefault();
    const data = new FormData(event.target);
    try {
      await logIn(data.get("username"), data.get("password"),
        (s) => showMessage(`Many students are logging in; trying again in ${Math.ceil(s)} s…`, "info"));
      await guarded(async () => showBench(await get("/auth/me")));
    } catch (error) {
      showMessage(error.status === 401 ? "Wrong user name or password." : describe(error));
    }
  });
  $("logout").addEventListener("click", () => guarded(async () => {
    await post("/auth/logout");
    showLogin("You are logged out.");
  }));
  $("new-session").addEventListener("click", () => guarded(newSession));
  $("session-list").addEventListener("change", (e) => guarded(() => selectSession(e.target.value)));
  $("run").addEventListener("click", () => act("run"));
  $("stop").addEventListener("click", () => act("stop"));
  $("reset").addEventListener("click", () => act("reset"));
  $("refresh-recordings").addEventListener("click", () => guarded(refreshSessions));
  $("plot-window").addEventListener("change", (e) => state.plots?.setWindow(Number(e.target.value)));
}

async function start() {
  wire();
  try {
    await showBench(await get("/auth/me"));
  } catch (error) {
    if (error.status === 401) showLogin();
    else showMessage(describe(error));
  }
}

start();
