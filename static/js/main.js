// The lab bench: log in, pick or open a rig session, set it up, run it, watch
// it (plots + 3D view), record what is worth keeping (Record) and download it.

import { del, describe, get, logIn, patch, post } from "./api.js";
import { bookedNow, linkLine, loadHardware, renderSlots, rigLabel } from "./booking.js";
import { SettingsForm } from "./controls.js";
import { CodePanel } from "./mycode.js";
import { LivePlots } from "./plots.js";
import { clearMessages, connectionBanner, renderNav, showMessage, topBar } from "./page.js";
import { RecordToggle, minutes, rate } from "./record.js";
import { OVERLAYS } from "./rigs.js";
import { flatten, groupsFor } from "./schema.js";
import { SampleStream } from "./stream.js";

const $ = (id) => document.getElementById(id);
// The sessions list (names, status, how much is recorded) is fetched this often while the tab is shown.
const LIST_REFRESH_MS = 2000;
const WINDOW_KEY = "dynolab.plotWindowS";

const state = {
  user: null,
  session: null,
  sessions: [],
  stream: null,
  plots: null,
  form: null,
  samples: 0,
  rigs: {},
  hardware: [],
};
// Read by the browser tests (and handy in the console).
window.__bench = state;
// The student's own controller, for the session shown (the fractional rig only).
const codePanel = new CodePanel($("my-code"), {
  onChange: () => state.session && selectSession(state.session.id),
  // The loop still says what the reference is (rad/s or rad); the rest of the built-in law is not used.
  onActive: (active) => state.form?.supersede((path) => path.startsWith("controller.") && path !== "controller.loop",
    active ? "Your own code drives this rig: these settings of the built-in controller are not used until you go " +
      "back to it (the loop still says what the reference is)." : null),
});
state.code = codePanel;
// Record / Stop recording: the rig plots either way; only a recording is kept (and counts on the quota).
const recordToggle = new RecordToggle($("record"), $("record-state"), {
  session: () => state.session,
  onChange: (session) => {
    state.session = { ...state.session, ...session };
    refreshSessions().catch(() => {});
  },
});
state.record = recordToggle;

/** A rig's short name as GET /rigs gives it ("Motor + brake": sim's RigKind.short_name). */
const rigName = (rig) => state.rigs[rig]?.name ?? rig;

// An instructor's list holds the course's sessions too: those say whose they are.
const sessionLabel = (s) => `${s.name || `${s.hardware?.name ?? rigName(s.rig)} ${String(s.id).slice(0, 6)}`}${
  s.owner && state.user && s.owner.id !== state.user.id ? ` (${s.owner.username})` : ""}`;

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
  clearInterval(state.listTimer);
  state.stream?.close();
  $("bench").hidden = true;
  $("who").hidden = true;
  $("session-pick").hidden = true;
  $("login-view").hidden = false;
  if (reason) showMessage(reason, "info");
}

async function showBench(user) {
  state.user = user;
  clearMessages();  // a "wrong password" from before this login is stale now
  $("login-view").hidden = true;
  $("bench").hidden = false;
  $("who").hidden = false;
  $("session-pick").hidden = false;
  $("who-name").textContent = `${user.username} (${user.role})`;
  renderNav(user);  // an instructor is offered the instructor page, a student the labs
  await loadRigs();
  await loadBackends();
  await loadPlots();
  await refreshSessions();
  // The first login opens a rig session on its own (README's Quick start says so).
  if (state.sessions.length === 0) await newSession();
  else await selectSession(lastSession());
  clearInterval(state.listTimer);
  state.listTimer = setInterval(() => {
    if (document.visibilityState === "visible" && state.user) {
      refreshSessions().catch(() => {});
      loadBackends().catch(() => {});
    }
  }, LIST_REFRESH_MS);
}

async function loadPlots() {
  if (state.plots) return;
  try {
    const { default: uPlot } = await import("/static/vendor/uplot/uPlot.esm.js");
    state.plots = new LivePlots($("plot-area"), uPlot, state.rigs);
    const saved = Number(localStorage.getItem(WINDOW_KEY));
    if ([5, 10, 30].includes(saved)) {
      $("plot-window").value = String(saved);
      state.plots.setWindow(saved);
    }
  } catch (error) {
    const note = document.createElement("p");
    note.className = "plot-error";
    note.textContent = "The plots cannot be drawn: uPlot is not installed on the server (run `npm ci` in the " +
      "repository root). The rig still runs and its recording can be downloaded.";
    $("plot-area").replaceChildren(note);
  }
}

/** The rigs the server runs, and the rig chooser from them: each by its short name, its title on hover. */
async function loadRigs() {
  const rigs = (await get("/rigs")).data;
  state.rigs = Object.fromEntries(rigs.map((r) => [r.rig, r]));
  const select = $("rig-kind");
  const keep = select.value;
  select.replaceChildren(...rigs.map((r) => {
    const option = document.createElement("option");
    option.value = r.rig;
    option.textContent = r.name;
    option.title = r.title;
    return option;
  }));
  if (state.rigs[keep]) select.value = keep;
}

/** The chooser: the simulator, then each hardware rig of the course with the student's booking. */
async function loadBackends() {
  state.hardware = await loadHardware();
  const select = $("backend");
  const key = state.hardware.map((r) => `${r.id}|${rigLabel(r)}`).join(";");
  if (key !== state.backendKey) {
    state.backendKey = key;
    const keep = select.value;
    const sim = document.createElement("option");
    sim.value = "";
    sim.textContent = "Simulator";
    select.replaceChildren(sim, ...state.hardware.map((r) => {
      const option = document.createElement("option");
      option.value = String(r.id);
      option.textContent = rigLabel(r);
      return option;
    }));
    select.value = state.hardware.some((r) => String(r.id) === keep) ? keep : "";
  }
  await chooseBackend(false);
}

const chosenRig = () => state.hardware.find((r) => String(r.id) === $("backend").value) ?? null;

/** A hardware rig chosen: it is a motor + brake rig, and its slots show. */
async function chooseBackend(redraw = true) {
  const rig = chosenRig();
  if (rig) $("rig-kind").value = rig.kind;
  $("rig-kind").disabled = Boolean(rig);
  if (redraw || rig?.id !== state.slotsFor) {
    state.slotsFor = rig?.id;
    await renderSlots(rig, refreshSlots, onSlotError);
  }
}

/** After a booking or a cancel: the chooser's labels and the slots again. */
async function refreshSlots() {
  await loadBackends();
  await renderSlots(chosenRig(), refreshSlots, onSlotError);
}

function onSlotError(error) {
  showMessage(describe(error));
  loadBackends().catch(() => {});
}

/** The settings form for a rig, from the server's declarations of its settings. */
function formFor(rig) {
  if (state.form && state.form.rig === rig) return state.form;
  state.form = new SettingsForm($("settings"), groupsFor(state.rigs[rig]), rig, () => {}, {
    apply: { session: () => state.session?.id, status: $("apply-state"), onApplied: applied,
      onError: (message) => showMessage(message) } });
  state.form.onInvalid = (msg) => showMessage(msg);
  return state.form;
}

/** The rig's own texts: the readout, the note under the plots, the 3D view's caption. */
function captionsFor(session) {
  const overlay = OVERLAYS[session.rig];
  const setup = state.form.values;
  if (state.plots && setup["rig.loadcell.arm_m"] !== undefined) state.plots.loadcellArmM = setup["rig.loadcell.arm_m"];
  $("unit-note").textContent = overlay?.unitNote(setup) ?? "";
  $("view-hint").textContent = overlay?.viewHint ?? "";
  $("readout").textContent = "";
}

async function refreshSessions() {
  state.sessions = (await get("/sessions")).data;
  const current = state.sessions.find((s) => s.id === state.session?.id);
  if (current && state.session) {
    state.session.name = current.name;
    state.session.status = current.status;
    state.session.link = current.link;
    state.session.recording = current.recording;
    state.session.recorded_samples = current.recorded_samples;
    renderLink(state.session);
  }
  const list = $("session-list");
  // Rebuilt only when something it shows changed, so an open drop-down is not snatched away.
  const key = state.sessions.map((s) => `${s.id}|${sessionLabel(s)}|${s.status}`).join(";");
  if (key !== state.listKey) {
    state.listKey = key;
    // A lab's rigs (one per lab the student opened) go under their own heading, not among the bench's.
    const bench = state.sessions.filter((s) => !s.lab);
    const labRigs = state.sessions.filter((s) => s.lab);
    const group = document.createElement("optgroup");
    group.label = "Lab rigs";
    group.append(...labRigs.map(sessionOption));
    list.replaceChildren(...bench.map(sessionOption), ...(labRigs.length ? [group] : []));
  }
  if (state.session) list.value = state.session.id;
  renderSessionName();
  renderRecordings();
  const storage = await get("/storage");
  renderStorage(storage);
  recordToggle.show(state.session, storage);
}

// A reload (or a link) opens the session the student was using: the address names it (?session=…),
// else the last one this browser opened for this user; a lab's rig only when nothing else is there.
const lastKey = () => `dynolab.session.${state.user?.username ?? ""}`;

function lastSession() {
  const ids = new Set(state.sessions.map((s) => s.id));
  const named = new URLSearchParams(location.search).get("session");
  let kept = null;
  try { kept = localStorage.getItem(lastKey()); } catch { /* storage off: the address alone */ }
  for (const id of [named, kept]) if (id && ids.has(id)) return id;
  return (state.sessions.find((s) => !s.lab) ?? state.sessions[0]).id;
}

function rememberSession(id) {
  const url = new URL(location.href);
  url.searchParams.set("session", id);
  history.replaceState(null, "", url);
  try { localStorage.setItem(lastKey(), id); } catch { /* storage off: the address keeps it */ }
}

function sessionOption(s) {
  const option = document.createElement("option");
  option.value = s.id;
  option.textContent = `${sessionLabel(s)} · ${s.status}`;
  return option;
}

async function newSession() {
  const rig = $("rig-kind").value;
  const hardware = chosenRig();
  if (hardware && !bookedNow(hardware)) {
    showMessage(`You have no slot of ${hardware.name} on now: book one in “Booking slots” first.`);
    return;
  }
  const label = hardware ? hardware.name : rigName(rig);
  const count = state.sessions.filter((s) => (hardware ? s.hardware?.id === hardware.id : !s.hardware && s.rig === rig))
    .length;
  const name = `${label} ${count + 1}`;
  const session = await post("/sessions", { rig, name, ...(hardware ? { hardware: hardware.id } : {}) });
  await refreshSessions();
  await selectSession(session.id);
  showMessage(`New session “${name}” opened: rename it above the Start button.`, "info");
}

function renderSessionName() {
  const none = !state.session;
  $("session-name").textContent = none ? "No session: press New rig session" : sessionLabel(state.session);
  $("rename").hidden = $("delete").hidden = none;
  $("reset").disabled = none;
  if (none) $("run").disabled = $("stop").disabled = true;
  if (none) recordToggle.show(null);
}

function startRename() {
  if (!state.session) return;
  $("rename-input").value = state.session.name || "";
  $("rename-form").hidden = false;
  $("session-name").hidden = $("rename").hidden = true;
  $("rename-input").focus();
  $("rename-input").select();
}

function endRename() {
  $("rename-form").hidden = true;
  $("session-name").hidden = false;
  renderSessionName();
}

async function saveRename(event) {
  event.preventDefault();
  const name = $("rename-input").value.trim();
  await guarded(async () => {
    const session = await patch(`/sessions/${encodeURIComponent(state.session.id)}`, { name });
    state.session = { ...state.session, name: session.name };
    endRename();
    await refreshSessions();
    showMessage(`Renamed to “${sessionLabel(session)}”.`, "info");
  });
}

async function deleteSession() {
  const s = state.session;
  if (!s) return;
  const span = s.recorded_samples ? ` and its ${(s.recorded_samples * s.sample_period_s).toFixed(1)} s recording` : "";
  if (!window.confirm(`Delete “${sessionLabel(s)}”${span}? This cannot be undone.`)) return;
  await guarded(async () => {
    await del(`/sessions/${encodeURIComponent(s.id)}`);
    state.stream?.close();
    state.stream = null;
    state.session = null;
    await refreshSessions();
    if (state.sessions.length) await selectSession(state.sessions[0].id);
    else {
      $("view").removeAttribute("src");
      $("status").textContent = "";
      state.plots?.reset(state.plots.samplePeriodS);
      renderSessionName();
    }
    showMessage(`Deleted “${sessionLabel(s)}”.`, "info");
  });
}

async function selectSession(id) {
  const session = await get(`/sessions/${encodeURIComponent(id)}`);
  state.session = session;
  rememberSession(session.id);
  $("session-list").value = session.id;
  $("rig-kind").value = session.rig;
  if (session.hardware && $("backend").value !== String(session.hardware.id)) {
    $("backend").value = String(session.hardware.id);
    await chooseBackend();
  }
  renderLink(session);
  const form = formFor(session.rig);
  form.load(flatten(session.setup));
  captionsFor(session);
  state.plots?.configure(session.rig, session.unmeasured ?? []);
  state.plots?.reset(session.sample_period_s);
  if (state.plots) state.plots.loop = session.setup.controller?.loop ?? "velocity";
  renderStatus(session);
  renderSessionName();
  openStream(session);
  renderRecordings();
  codePanel.show(session).catch((error) => showMessage(describe(error)));
  showView(session);
}

// The 3D view can be switched off per browser: on a machine without a graphics card it is drawn in
// software, which costs a small laptop a core. The choice is kept across visits (localStorage).
const VIEW_KEY = "dynolab.view";

function viewWanted() {
  return localStorage.getItem(VIEW_KEY) !== "off";
}

function showView(session) {
  const view = `/sessions/${encodeURIComponent(session.id)}/view/`;
  const on = viewWanted();
  $("view-on").checked = on;
  $("view").hidden = !on;
  $("view-off").hidden = on;
  $("view-open").href = view;
  if (!on) {
    $("view").removeAttribute("src");
    $("view-loading").hidden = true;
  } else if ($("view").getAttribute("src") !== view) {
    // Drawn in software (no graphics card), the view takes seconds to appear: say so rather than show a blank.
    $("view-loading").hidden = false;
    $("view").src = view;
  }
}


function openStream(session, samples = session.samples) {
  state.stream?.close();
  state.samples = samples;
  // The chart window filled from the recording (a reload, a session switch or a longer window shows
  // the history at once), not at the recording's start.
  const dt = session.sample_period_s;
  const from = Math.max(0, samples - Math.ceil((state.plots?.windowS ?? 10) / dt));
  const columns = state.plots ? state.plots.columns().filter((c) => session.columns.includes(c)) : [];
  state.stream = new SampleStream(session.id, columns, {
    samples: (start, data, gap) => {
      state.plots?.add(start, data, gap);
      state.samples = start + (data.t ? data.t.length : 0);
      renderReadout(data);
    },
    status: (frame) => {
      if (state.session) {
        state.session.status = frame.status;
        if (frame.link !== undefined) state.session.link = frame.link;
        renderLink(state.session);
      }
      renderStatus({ ...state.session, ...frame });
      codePanel.status(frame);
    },
    error: (message) => showMessage(message),
    connection: (up) => {
      connectionBanner(up);
      if (!up) return renderStatus({ ...state.session, status: "unknown", message: "no connection to the server" });
      // Back: the session as the server now has it (after a restart: stopped, "the recording is kept").
      return guarded(async () => {
        state.session = await get(`/sessions/${encodeURIComponent(session.id)}`);
        renderStatus(state.session);
      });
    },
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
  recordToggle.show(session);
}

/** A hardware session's board link: jitter and missed deadlines of the run, shown with it. */
function renderLink(session) {
  const line = session?.hardware ? linkLine(session.link) : "";
  $("link").textContent = line;
  $("link").hidden = !line;
}

function renderReadout(data) {
  const rig = state.session?.rig;
  const overlay = OVERLAYS[rig];
  if (overlay) $("readout").textContent = overlay.readout(data, state.form.values, state.rigs[rig].column_units);
}

function applied(session, keys) {
  state.session = session ?? state.session;
  if (keys.includes("rig.sample_period_s")) state.plots?.reset(state.session.sample_period_s);
  if (state.plots) state.plots.loop = state.session.setup.controller?.loop ?? "velocity";
  captionsFor(state.session);
  renderStatus(state.session);
}

async function act(action) {
  await guarded(async () => {
    const session = await patch(`/sessions/${encodeURIComponent(state.session.id)}`, { action });
    state.session = session ?? state.session;
    if (action === "reset") {
      state.plots?.reset(state.session.sample_period_s);
      showMessage(state.session.recording
        ? "Reset: the rig is at rest at t = 0 (the recording goes on; its CSV starts a new segment)."
        : "Reset: the rig is at rest at t = 0.", "info");
    }
    renderStatus(state.session);
    await refreshSessions();
  });
}

function renderRecordings() {
  const list = $("recordings");
  list.replaceChildren(...state.sessions.map((s) => {
    const li = document.createElement("li");
    if (s.id === state.session?.id) li.className = "current";
    const label = document.createElement("span");
    const when = s.created_at ? ` · ${new Date(s.created_at).toLocaleString()}` : "";
    // What is on disk (only while Record was on), as the list said at its last refresh.
    const samples = s.recorded_samples;
    const span = samples ? ` · ${(samples * s.sample_period_s).toFixed(1)} s recorded` : " · nothing recorded";
    label.textContent = `${sessionLabel(s)}${when}${span}`;
    label.dataset.samples = String(samples);
    const link = document.createElement("a");
    link.href = `/api/v1/sessions/${encodeURIComponent(s.id)}/recording.csv`;
    link.textContent = "CSV";
    link.setAttribute("download", "");
    li.append(label, link);
    return li;
  }));
  if (state.sessions.length === 0) list.textContent = "No recordings yet.";
}

const megabytes = (n) => (n >= 1e9 ? `${(n / 1e9).toFixed(1)} GB` : `${(n / 1e6).toFixed(n >= 1e8 ? 0 : 1)} MB`);

/** What the student's recordings take on the server's disk, against their quota. */
function renderStorage(storage) {
  const el = $("storage");
  const { used_bytes: used, quota_bytes: quota, disk_ok: diskOk } = storage;
  const pct = quota ? Math.min(100, (100 * used) / quota) : 0;
  let text = quota
    ? `Storage: ${megabytes(used)} of ${megabytes(quota)} used (${pct.toFixed(pct < 10 ? 1 : 0)} %)`
    : `Storage: ${megabytes(used)} used`;
  if (quota && used >= quota) text += " — full: delete sessions you no longer need to run again.";
  else if (storage.minutes_left !== null && storage.minutes_left !== undefined) {
    text += ` — recording ${rate(storage.recording_bytes_per_s)}: ${minutes(storage.minutes_left)} left`;
  }
  if (!diskOk) text += " The server's disk is full: no rig may start for now.";
  el.textContent = text;
  el.classList.toggle("full", !diskOk || Boolean(quota && used >= 0.9 * quota));
}

function wire() {
  $("login-form").addEventListener("submit", async (event) => {
    event.preventDefault();
    const data = new FormData(event.target);
    try {
      await logIn(data.get("username"), data.get("password"),
        (s) => showMessage(`Many students are logging in; trying again in ${Math.ceil(s)} s…`, "info"));
      clearMessages();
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
  $("view").addEventListener("load", () => { $("view-loading").hidden = true; });
  $("backend").addEventListener("change", () => guarded(() => chooseBackend()));
  $("session-list").addEventListener("change", (e) => guarded(() => selectSession(e.target.value)));
  $("run").addEventListener("click", () => act("run"));
  $("stop").addEventListener("click", () => act("stop"));
  $("reset").addEventListener("click", () => act("reset"));
  $("rename").addEventListener("click", startRename);
  $("rename-form").addEventListener("submit", saveRename);
  $("rename-input").addEventListener("keydown", (e) => { if (e.key === "Escape") endRename(); });
  $("delete").addEventListener("click", deleteSession);
  $("view-on").addEventListener("change", (e) => {
    localStorage.setItem(VIEW_KEY, e.target.checked ? "on" : "off");
    if (state.session) showView(state.session);
  });
  $("plot-window").addEventListener("change", (e) => {
    const seconds = Number(e.target.value);
    localStorage.setItem(WINDOW_KEY, String(seconds));
    state.plots?.setWindow(seconds);
    // A longer window is filled from the recording at once.
    if (state.session) openStream(state.session, state.samples);
  });
}

async function start() {
  topBar();
  wire();
  try {
    await showBench(await get("/auth/me"));
  } catch (error) {
    if (error.status === 401) showLogin();
    else showMessage(describe(error));
  }
}

start();
