// What a submission sent (its `answer`, as the server stored it), drawn beside its checks: each number
// with its unit as the task's schema gives it, a setup's settings by their labels, a recording window by
// its samples and times, a controller's code in a <pre> (folded away when long). The server shows it
// only to the submission's student and the course's instructors.

import { el } from "./page.js";

/** Lines of code shown open; a longer controller is folded (its first lines say what it is). */
export const CODE_OPEN_LINES = 12;

/** A number exactly as it was sent (1.2 stays 1.2, not 1.200), a choice or a flag as text. */
const shown = (v) => (v === null || v === undefined ? "—" : typeof v === "object" ? JSON.stringify(v) : String(v));

function valuesTable(values) {
  return el("table", { class: "sent-values" }, el("tbody", {}, ...values.map((v) => el("tr", { "data-name": v.name },
    el("th", { scope: "row", text: v.label || v.name, title: v.name }),
    el("td", { class: "num", text: `${shown(v.value)}${v.unit ? ` ${v.unit}` : ""}` })))));
}

function codeBlock(code) {
  const lines = code.split("\n").length;
  const pre = el("pre", { class: "sent-code", text: code });
  if (lines <= CODE_OPEN_LINES) return pre;
  return el("details", { class: "sent-code-fold" }, el("summary", { text: `The code (${lines} lines)` }), pre);
}

function windowLine(w) {
  const times = w.start_s !== null && w.start_s !== undefined && w.end_s !== null && w.end_s !== undefined
    ? ` (t ${(+w.start_s).toFixed(3)} – ${(+w.end_s).toFixed(3)} s)` : "";
  return el("p", { class: "sent-window", text: `Samples ${w.from_index} – ${w.to_index} of session ` +
    `${w.session_id.slice(0, 8)}…${times}` });
}

/** The block for `answer` (a submission's), or null if nothing was stored. */
export function sentBlock(answer) {
  if (!answer || answer.raw === null || answer.raw === undefined) return null;
  const parts = [];
  if (answer.values?.length) parts.push(valuesTable(answer.values));
  if (answer.code) parts.push(codeBlock(answer.code));
  if (answer.window) parts.push(windowLine(answer.window));
  // A task no longer in its sheet: what was stored, as it was.
  if (!parts.length) parts.push(el("pre", { class: "sent-code", text: JSON.stringify(answer.raw, null, 2) }));
  return el("section", { class: "sent", "aria-label": "What was sent" }, el("h5", { text: "Sent" }), ...parts);
}
