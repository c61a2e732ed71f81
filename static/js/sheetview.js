// A lab sheet as a student sees it (GET /api/v1/labs/{lab}): title, rig,
// deadline, the rendered Markdown, what the sheet fixes and which of the
// rig's parameters are the student's own to measure. Used by the lab page
// and by the instructor's preview.

import { renderMarkdown } from "./markdown.js";
import { el, when } from "./page.js";

export const RIG_NAMES = { fractional: "Motor + brake rig", dynamic: "Two-machine (LV) rig" };

/** The lab's deadline for `course` (else its first publication's). */
export function deadlineOf(lab, course) {
  const pubs = lab.publications ?? [];
  const pub = pubs.find((p) => p.course === course) ?? pubs[0];
  return pub?.deadline ?? null;
}

const show = (v) => (typeof v === "number" ? String(+v.toPrecision(6)) : JSON.stringify(v));

/** Fill `root` (any element) with the sheet: head, variant box, body. `rig` (GET /rigs' entry) names the settings. */
export async function renderSheet(root, lab, course, variant = null, rig = null) {
  const labels = Object.fromEntries((rig?.settings ?? []).map((s) => [s.path, s.unit ? `${s.label} [${s.unit}]` : s.label]));
  const named = (k) => (labels[k] ? [`${labels[k]} `, el("code", { text: k })] : [el("code", { text: k })]);
  const deadline = deadlineOf(lab, course);
  const body = el("div", { class: "sheet-body" });
  const rows = [];
  const fixed = Object.entries(lab.fixed ?? {});
  if (fixed.length) {
    rows.push(el("h3", { text: "Fixed by the sheet (greyed out on your rig)" }), el("ul", {}, ...fixed.map(([k, v]) =>
      el("li", {}, ...named(k), ` = ${show(v)}`))));
  }
  if (variant && Object.keys(variant).length) {
    rows.push(el("h3", { text: "This student's variant" }), el("ul", {}, ...Object.entries(variant).map(([k, v]) =>
      el("li", {}, ...named(k), ` = ${show(v)}`))));
  } else if (lab.randomised?.length) {
    rows.push(el("h3", { text: "Your own rig" }), el("p", { class: "hint", text: "These parameters of your rig are " +
      "your own (drawn for you, the grader uses the same): measure them on your bench." }),
    el("ul", {}, ...lab.randomised.map((k) => el("li", {}, ...named(k)))));
  }
  root.replaceChildren(
    el("header", { class: "sheet-head" }, el("h2", { class: "lab-title", text: lab.title }),
      el("p", { class: "meta", text: [RIG_NAMES[lab.rig] ?? lab.rig, lab.version ? `version ${lab.version}` : null,
        deadline ? `deadline ${when(deadline)}` : "no deadline"].filter(Boolean).join(" · ") })),
    ...(rows.length ? [el("div", { class: "variant" }, ...rows)] : []),
    body);
  await renderMarkdown(body, lab.markdown ?? "");
}
