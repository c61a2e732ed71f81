// A lab sheet as a student sees it (GET /api/v1/labs/{lab}): title, rig,
// deadline, the rendered Markdown, what the sheet fixes and which of the
// rig's parameters are the student's own to measure. Used by the lab page
// and by the instructor's preview.

import { renderMarkdown } from "./markdown.js";
import { el, when } from "./page.js";

/** The lab's deadline for `course` (else its first publication's). */
export function deadlineOf(lab, course) {
  const pubs = lab.publications ?? [];
  const pub = pubs.find((p) => p.course === course) ?? pubs[0];
  return pub?.deadline ?? null;
}

const show = (v) => (typeof v === "number" ? String(+v.toPrecision(6)) : JSON.stringify(v));

/** Fill `root` (any element) with the sheet: head, variant box, body. `rig` (GET /rigs' entry) names the settings. */
export async function renderSheet(root, lab, course, variant = null, rig = null) {
  // A setting by the label and unit the bench's form shows it with ("Control period = 0.001 s"); its path
  // (what the API and the sheet call it) in the tooltip. A path no rig declares shows as itself.
  const declared = Object.fromEntries((rig?.settings ?? []).map((s) => [s.path, s]));
  const named = (k) => (declared[k] ? [el("span", { title: k, text: declared[k].label })] : [el("code", { text: k })]);
  const shown = (k, v) => (typeof v === "string" ? v
    : `${show(v)}${declared[k]?.unit && typeof v === "number" ? ` ${declared[k].unit}` : ""}`);
  const valued = (k, v) => [...named(k), ` = ${shown(k, v)}`];
  // The instructor's preview of a variant: the path too, as the sheet they write names it.
  const withPath = (k, v) => [...valued(k, v), " ", el("code", { class: "path", text: k })];
  const deadline = deadlineOf(lab, course);
  const body = el("div", { class: "sheet-body" });
  const rows = [];
  const fixed = Object.entries(lab.fixed ?? {});
  if (fixed.length) {
    rows.push(el("h3", { text: "Fixed by the sheet (greyed out on your rig)" }), el("ul", {}, ...fixed.map(([k, v]) =>
      el("li", {}, ...valued(k, v)))));
  }
  if (variant && Object.keys(variant).length) {
    rows.push(el("h3", { text: "This student's variant" }), el("ul", {}, ...Object.entries(variant).map(([k, v]) =>
      el("li", {}, ...withPath(k, v)))));
  } else if (lab.randomised?.length) {
    rows.push(el("h3", { text: "Your own rig" }), el("p", { class: "hint", text: "These parameters of your rig are " +
      "your own (drawn for you, the grader uses the same): measure them on your bench." }),
    el("ul", {}, ...lab.randomised.map((k) => el("li", {}, ...named(k)))));
  }
  root.replaceChildren(
    el("header", { class: "sheet-head" }, el("h2", { class: "lab-title", text: lab.title }),
      el("p", { class: "meta", text: [rig?.name ?? lab.rig, lab.version ? `version ${lab.version}` : null,
        deadline ? `deadline ${when(deadline)}` : "no deadline"].filter(Boolean).join(" · ") })),
    ...(rows.length ? [el("div", { class: "variant" }, ...rows)] : []),
    body);
  await renderMarkdown(body, lab.markdown ?? "");
}

// A task's specification: the student's own numbers to meet (a classmate's differ); `values` (the preview's
// task → name → value of a chosen student) stands in for the student's own, else an instructor reads the ranges.
export function specBox(task, values = null) {
  const drawn = values?.[task.id];
  const specs = (task.specs ?? []).map((s) => (drawn && s.name in drawn ? { ...s, value: drawn[s.name] } : s));
  if (!specs.length) return null;
  const items = specs.map((s) => {
    const unit = s.unit ? ` ${s.unit}` : "";
    const value = s.value !== null && s.value !== undefined ? `${Number(s.value.toPrecision(6))}${unit}`
      : s.choices ? `one of ${s.choices.join(", ")}${unit}` : `drawn from ${s.low}…${s.high}${unit}`;
    const where = s.setting ? el("span", { class: "hint", text: ` (set ${s.setting} on your bench)` }) : null;
    return el("li", { "data-spec": s.name }, el("span", { text: `${s.label}: ` }), el("strong", { text: value }),
      ...(where ? [where] : []));
  });
  return el("div", { class: "specs" }, el("h4", { text: "Your specification" }), el("ul", {}, ...items));
}
