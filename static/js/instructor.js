// The instructor's page (not the student's bench): lab sheets, gradebook,
// roster and the course's rig sessions with their owners, one tab each.

import { describe, get } from "./api.js";
import { initGradebook, refreshGradebook } from "./gradebook.js";
import { $, el, renderNav, renderWho, requireLogin, showMessage, topBar } from "./page.js";
import { initRigs, refreshRigs, setRigStudents } from "./rigadmin.js";
import { initRoster, refreshRoster } from "./roster.js";
import { initSheets, setStudents, sheetsState } from "./sheets.js";

// sheets: the sheet tab's state, its editor among it (the browser tests read the editor's text there).
const state = { user: null, tab: "sheets", ready: false, sheets: sheetsState };
window.__instructor = state;

const LOADERS = {
  sheets: async () => {},
  gradebook: () => refreshGradebook(),
  roster: () => refreshRoster(studentsChanged),
  sessions: () => refreshSessions(),
  rigs: () => refreshRigs(),
};

/** The roster's students, for the sheet preview and for booking a rig. */
function studentsChanged(students) {
  setStudents(students);
  setRigStudents(students);
}

async function show(tab) {
  state.tab = tab;
  for (const b of document.querySelectorAll(".tabs button")) b.setAttribute("aria-selected", String(b.dataset.tab === tab));
  for (const p of document.querySelectorAll("[role=tabpanel]")) p.hidden = p.id !== `tab-${tab}`;
  history.replaceState(null, "", `#${tab}`);
  try {
    await LOADERS[tab]();
  } catch (error) {
    showMessage(describe(error));
  }
}

async function refreshSessions() {
  const sessions = (await get("/sessions")).data;
  const head = el("tr", {}, ...["Owner", "Name", "Rig", "Lab", "Status", "Recorded", "Created", ""].map((h) => el("th", { text: h })));
  $("sessions-table").replaceChildren(el("thead", {}, head), el("tbody", {}, ...sessions.map((s) => el("tr", { "data-session": s.id },
    el("td", { text: s.owner?.username ?? "?" }), el("td", { text: s.name || s.id.slice(0, 8) }), el("td", { text: s.hardware ? `${s.rig} on ${s.hardware.name}` : s.rig }),
    el("td", { text: s.lab ?? "—" }), el("td", { text: s.status }),
    el("td", { class: "num", text: `${(s.samples * s.sample_period_s).toFixed(1)} s` }),
    el("td", { text: s.created_at ? new Date(s.created_at).toLocaleString() : "" }),
    el("td", {}, el("a", { href: `/api/v1/sessions/${encodeURIComponent(s.id)}/recording.csv`, download: "", text: "CSV" }))))));
}

async function start() {
  topBar();
  const main = $("instructor");
  state.user = await requireLogin(main);
  renderNav(state.user);
  renderWho(state.user);
  if (state.user.role !== "instructor") {
    main.replaceChildren(el("div", { class: "narrow" }, el("h2", { text: "This page is for instructors" }),
      el("p", {}, "Your labs are on ", el("a", { href: "/labs", text: "the lab list" }), ".")));
    return;
  }
  const rigs = (await get("/rigs")).data;
  const units = Object.assign({}, ...rigs.map((r) => r.units));
  for (const b of document.querySelectorAll(".tabs button")) b.addEventListener("click", () => show(b.dataset.tab));
  $("sessions-refresh").addEventListener("click", () => refreshSessions().catch((e) => showMessage(describe(e))));
  initRoster(state.user, studentsChanged);
  initRigs();
  await initGradebook(state.user, units);
  await initSheets(state.user);
  await refreshRoster(studentsChanged);
  const wanted = location.hash.slice(1);
  await show(LOADERS[wanted] ? wanted : "sheets");
  state.ready = true;
}

start().catch((error) => showMessage(describe(error)));
