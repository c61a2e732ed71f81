// The audit of the chosen sheet (GET /labs/{id}/audit): per task, a blind guesser's chance, a copied
// classmate's answer's chance, and the shares of variants the reference and an honest student pass.
// Computed on demand (seconds), so the button says it is working until the table comes back.

import { describe, get } from "./api.js";
import { $, el } from "./page.js";

const FIGURES = [["guess", "Guess passes", "guess_max", "max"], ["copy", "Copy passes", "copy_max", "max"],
  ["reference", "Reference full marks", "reference_min", "min"], ["honest", "Honest full marks", "honest_min", "min"]];

function pct(x) {
  return `${Math.round(x * 100)} %`;
}

function cell(figure, limit, side) {
  if (figure.rate === null) return el("td", { class: "hint", text: figure.note, title: figure.note });
  const bad = side === "max" ? figure.rate > limit : figure.rate < limit;
  const sim = figure.simulated !== null && figure.simulated !== undefined && figure.simulated !== figure.rate
    ? ` (simulated ${pct(figure.simulated)})` : "";
  return el("td", { class: bad ? "bad" : "good", title: `${figure.note} — n = ${figure.n}`,
    text: `${pct(figure.rate)}${sim}${bad ? ` — ${side === "max" ? "at most" : "at least"} ${pct(limit)}` : ""}` });
}

export async function runAudit(labId) {
  const box = $("audit-box");
  const button = $("audit");
  const variants = $("audit-variants").value;
  button.disabled = true;
  box.replaceChildren(el("p", { class: "hint", role: "status", text: `Auditing ${labId} on ${variants} variants…` }));
  try {
    const audit = await get(`/labs/${encodeURIComponent(labId)}/audit?variants=${encodeURIComponent(variants)}`);
    const head = el("tr", {}, el("th", { text: "Task" }), ...FIGURES.map(([, label]) => el("th", { text: label })));
    const rows = audit.tasks.map((t) => el("tr", { "data-task": t.task }, el("td", { text: t.task }),
      ...FIGURES.map(([key, , limit, side]) => cell(t[key], t.thresholds[limit], side))));
    box.replaceChildren(el("table", { class: "grid audit" }, head, ...rows),
      el("p", { class: "hint", text: `${audit.variants} variants drawn; the tasks that run the rig are audited by ` +
        "dynolab lab audit on the command line (seconds per variant)." }));
  } catch (error) {
    box.replaceChildren(el("p", { class: "hint", role: "alert", text: describe(error) }));
  } finally {
    button.disabled = false;
  }
}
