// A task's submit form, built from its JSON Schema (GET /api/v1/labs/{lab}:
// each task's `schema`, which is also the rule the server's 422 applies):
// answer fields with their units, a controller setup (the rig's own
// declarations, x-settings, drawn by the bench's settings form), a window
// of one of the student's own recordings, or a controller's code.

import { codeEditor, controllerTemplate } from "./codeeditor.js";
import { SettingsForm } from "./controls.js";
import { el } from "./page.js";
import { OVERLAYS } from "./rigs.js";
import { fieldOf, parseNumber, toPatch } from "./schema.js";

/** Which kind of submission a schema asks for: "setup", "window", "code" or "answer". */
export function kindOf(schema) {
  const props = schema?.properties ?? {};
  if (props.setup && props.setup["x-settings"]) return "setup";
  if (props.code && props.code["x-code"]) return "code";
  if (props.window || props.session_id || schema?.["x-columns"]) return "window";
  return "answer";
}

class AnswerFields {
  constructor(box, schema, prefix) {
    this.schema = schema;
    this.inputs = new Map();
    for (const [name, prop] of Object.entries(schema.properties ?? {})) {
      const id = `${prefix}-${name}`;
      let input;
      if (prop.enum) {
        input = el("select", { id, name }, el("option", { value: "", text: "— choose —" }),
          ...prop.enum.map((v) => el("option", { value: v, text: v })));
      } else {
        input = el("input", { id, name, type: "text", inputmode: "decimal", autocomplete: "off",
          placeholder: prop.type === "integer" ? "a whole number" : "a number" });
      }
      box.append(el("label", { class: "answer-field", for: id },
        el("span", { class: "name", text: prop.title || name }), input,
        el("span", { class: "unit", text: prop["x-unit"] ?? "" })));
      this.inputs.set(name, { prop, input });
    }
  }

  /** The answer as typed; an empty or unreadable number is sent as typed so the server names it (422). */
  value() {
    const out = {};
    for (const [name, { prop, input }] of this.inputs) {
      if (prop.enum) {
        if (input.value !== "") out[name] = input.value;
        continue;
      }
      const text = input.value.trim();
      if (text === "") continue;
      const n = parseNumber(text);
      out[name] = Number.isFinite(n) ? n : text;
    }
    return out;
  }

  mark(field) {
    for (const [name, { input }] of this.inputs) input.classList.toggle("bad", name === field);
  }
}

class SetupFields {
  constructor(box, schema, prefix, rigInfo, bench) {
    this.bench = bench;
    const settings = Object.values(schema.properties.setup["x-settings"]);
    const overlay = OVERLAYS[rigInfo?.rig] ?? {};
    // Every setting the task allows is shown: the task's own run decides the controller (say AFC), which the
    // student's bench may not have chosen, so "applies when controller.kind is afc" must not hide it here.
    const fields = settings.map((s) => ({ ...fieldOf(s, rigInfo?.loop_unit, overlay), when: () => true }));
    this.keys = fields.map((f) => f.key);
    const form = el("div", { class: "settings setup-fields" });
    const copy = el("button", { type: "button", class: "quiet copy", text: "copy from my rig",
      title: "Put the values your lab rig uses now into this form", onclick: () => this.copyFromRig() });
    box.append(el("p", { class: "hint" }, `The grader re-runs these settings on your own rig variant, also in runs you have not seen. `, copy), form);
    this.form = new SettingsForm(form, [{ title: "Your settings", open: true, fields }], rigInfo?.rig, () => {},
      { idPrefix: prefix });
    this.copyFromRig();
  }

  copyFromRig() {
    const values = this.bench?.values?.();
    if (values) this.form.load(values);
  }

  value() {
    return toPatch(this.form.values, this.keys);
  }

  mark(field) {
    const path = String(field ?? "").replace(/^setup\./, "");
    for (const { field: f, row } of this.form.rows.values()) row.classList.toggle("invalid", f.key === path);
  }
}

class WindowFields {
  constructor(box, schema, prefix, bench) {
    this.schema = schema;
    this.bench = bench;
    this.recording = el("select", { id: `${prefix}-recording`, name: "recording" });
    this.start = el("input", { id: `${prefix}-start`, type: "text", inputmode: "decimal", value: "0" });
    this.end = el("input", { id: `${prefix}-end`, type: "text", inputmode: "decimal" });
    this.span = el("span", { class: "hint" });
    box.append(
      el("p", { class: "hint", text: "Submit a window of one of your recordings of this lab: the server reads the " +
        "samples from its own copy (nothing is uploaded) and checks they ran under the lab's settings." }),
      el("label", { class: "answer-field", for: this.recording.id }, el("span", { class: "name", text: "Recording" }),
        this.recording, el("span", { class: "unit" })),
      el("label", { class: "answer-field", for: this.start.id }, el("span", { class: "name", text: "From" }),
        this.start, el("span", { class: "unit", text: "s into the recording" })),
      el("label", { class: "answer-field", for: this.end.id }, el("span", { class: "name", text: "To" }),
        this.end, el("span", { class: "unit", text: "s into the recording" })),
      el("p", {}, el("button", { type: "button", class: "quiet", text: "the whole recording",
        onclick: () => { this.start.value = "0"; this.end.value = String(+this.duration().toPrecision(9)); } }), this.span));
    this.recording.addEventListener("change", () => this.describe());
    this.refresh();
  }

  chosen() {
    return this.sessions().find((x) => x.id === this.recording.value);
  }

  duration() {
    const s = this.chosen();
    return s ? s.samples * s.sample_period_s : 0;
  }

  sessions() {
    return this.bench?.recordings?.() ?? [];
  }

  /** The student's recordings of this lab; keeps the choice. */
  refresh() {
    const keep = this.recording.value;
    const sessions = this.sessions();
    this.recording.replaceChildren(...sessions.map((s) => el("option", { value: s.id,
      text: `${s.name || s.id.slice(0, 6)} · ${(s.samples * s.sample_period_s).toFixed(1)} s` })));
    if (keep && sessions.some((s) => s.id === keep)) this.recording.value = keep;
    this.describe();
  }

  describe() {
    const d = this.duration();
    this.span.textContent = d ? ` (${d.toFixed(1)} s recorded)` : " (nothing recorded yet: run the rig first)";
    if (!this.end.value && d) this.end.value = String(+d.toPrecision(9));
  }

  /** {session_id, from_index, to_index}: the seconds typed as sample indices of the recording (to: one past). */
  value() {
    const s = this.chosen();
    const dt = s?.sample_period_s ?? 1e-3;
    const start = parseNumber(this.start.value);
    const end = parseNumber(this.end.value);
    const index = (x, text) => (Number.isFinite(x) ? Math.round(x / dt) : text);
    let to = index(end, this.end.value);
    if (typeof to === "number" && s) to = Math.min(to, s.samples);
    return { session_id: this.recording.value, from_index: index(start, this.start.value), to_index: to };
  }

  mark(field) {
    const f = String(field ?? "");
    this.start.classList.toggle("bad", f === "from_index" || f === "window.start_s");
    this.end.classList.toggle("bad", f === "to_index" || f === "window.end_s" || f === "window");
    this.recording.classList.toggle("bad", f.startsWith("recording") || f === "session_id");
  }
}

/** A code task's editor: {"code": text}; the server's field is always "code", the line comes with the fault. */
class CodeFields {
  constructor(box, schema, prefix) {
    const prop = schema.properties.code;
    this.editor = codeEditor(box, { id: `${prefix}-code`, value: controllerTemplate(prop["x-params"]),
      label: prop.title });
  }

  value() {
    return { code: this.editor.value() };
  }

  mark(field, line) {
    this.editor.textarea.classList.toggle("bad", field === "code");
    this.editor.markLine(field === "code" ? line : null);
  }
}

/**
 * The fields of a task's form in `box`. `bench` lends the student's lab rig: `values()` its settings
 * by path, `recordings()` their sessions. Returns {kind, value(), mark(field), refresh()}.
 */
export function answerForm(box, schema, prefix, rigInfo, bench) {
  const kind = kindOf(schema);
  const fields = kind === "setup" ? new SetupFields(box, schema, prefix, rigInfo, bench)
    : kind === "window" ? new WindowFields(box, schema, prefix, bench)
      : kind === "code" ? new CodeFields(box, schema, prefix) : new AnswerFields(box, schema, prefix);
  return { kind, value: () => fields.value(), mark: (f, line) => fields.mark(f, line), refresh: () => fields.refresh?.(),
    fields };
}
