// The instructor's hardware rigs: register one with its board's address, see each with its status
// (in use, the slot on now, the board link's state, fault and jitter), book a slot for a student,
// pre-empt the booking on now and e-stop.

import { del, describe, get, post } from "./api.js";
import { hhmm, linkLine } from "./booking.js";
import { $, el, showMessage } from "./page.js";

const state = { rigs: [], students: [] };
window.__rigs = state;

/** The roster's students, for "book for a student". */
export function setRigStudents(students) {
  state.students = students;
  const sel = $("book-student");
  const keep = sel.value;
  sel.replaceChildren(...students.map((s) => el("option", { value: s.username, text: s.username })));
  if (students.some((s) => s.username === keep)) sel.value = keep;
}

function statusOf(rig) {
  const parts = [rig.in_use ? "in use" : "idle"];
  if (rig.current) parts.push(`booked now by ${rig.current.user ?? "?"} until ${hhmm(rig.current.ends_at)}`);
  if (rig.link) parts.push(linkLine(rig.link));
  return parts.join(" · ");
}

async function act(label, call) {
  try {
    await call();
    showMessage(label, "info");
  } catch (error) {
    showMessage(describe(error));
  }
  await refreshRigs();
}

export async function refreshRigs() {
  state.rigs = (await get("/hardware")).data;
  const head = el("tr", {}, ...["Name", "Address", "Status", ""].map((h) => el("th", { text: h })));
  $("rig-table").replaceChildren(el("thead", {}, head), el("tbody", {}, ...state.rigs.map((r) => el("tr", { "data-rig": r.name },
    el("td", { text: r.name }), el("td", {}, el("code", { text: r.address ?? "" })),
    el("td", { class: "rig-status", text: statusOf(r) }),
    el("td", {},
      el("button", { type: "button", class: "danger estop", text: "E-stop",
        onclick: () => act(`${r.name}: emergency stop sent.`, () => post(`/hardware/${r.id}/estop`)) }), " ",
      el("button", { type: "button", class: "preempt", text: "Pre-empt", disabled: !r.current,
        onclick: () => act(`${r.name}: the booking on now ended.`, () => post(`/hardware/${r.id}/preempt`)) }), " ",
      el("button", { type: "button", class: "quiet danger", text: "remove",
        onclick: () => window.confirm(`Remove ${r.name}? Its bookings go with it.`) &&
          act(`${r.name} removed.`, () => del(`/hardware/${r.id}`)) }))))));
  if (!state.rigs.length) $("rig-table").replaceChildren(el("caption", { text: "No rig registered yet." }));
  const pick = $("book-rig");
  const keep = pick.value;
  pick.replaceChildren(...state.rigs.map((r) => el("option", { value: String(r.id), text: r.name })));
  if (state.rigs.some((r) => String(r.id) === keep)) pick.value = keep;
  await refreshSlotPick();
}

async function refreshSlotPick() {
  const rig = $("book-rig").value;
  if (!rig) return $("book-slot").replaceChildren();
  const slots = (await get(`/hardware/${rig}/slots?hours=12`)).data;
  $("book-slot").replaceChildren(...slots.map((s) => el("option", { value: s.starts_at,
    text: `${hhmm(s.starts_at)}–${hhmm(s.ends_at)} · ${s.status === "free" ? "free" : `${s.status} ${s.user ?? ""}`}`,
    disabled: s.status === "booked" || s.status === "yours" })));
}

export function initRigs() {
  $("register-rig").addEventListener("submit", (event) => {
    event.preventDefault();
    const name = $("rig-name").value.trim();
    act(`Registered ${name}.`, async () => {
      await post("/hardware", { name, address: $("rig-address").value.trim() });
      $("rig-name").value = $("rig-address").value = "";
    });
  });
  $("book-rig").addEventListener("change", () => refreshSlotPick().catch((e) => showMessage(describe(e))));
  $("book-for").addEventListener("submit", (event) => {
    event.preventDefault();
    const student = $("book-student").value;
    const slot = $("book-slot").selectedOptions[0]?.textContent ?? "";
    act(`Booked ${slot.split(" · ")[0]} for ${student}.`, () => post(`/hardware/${$("book-rig").value}/bookings`,
      { starts_at: $("book-slot").value, student }));
  });
  $("rigs-refresh").addEventListener("click", () => refreshRigs().catch((e) => showMessage(describe(e))));
}
