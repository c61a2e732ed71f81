// A task's submit form, built from its JSON Schema (GET /api/v1/labs/{lab}:
// each task's `schema`, which is also the rule the server's 422 applies):
// answer fields with their units, a controller setup (the rig's own
// declarations, x-settings, drawn by the bench's settings form), a window
// of one of the student's own recordings, or a controller's code. Each
// kind's check() reads every field as the server's rule would, before
// anything is sent: a malformed field is marked with its reason, and a
// form never sends a value the student did not type.

import { codeEditor, controllerTemplate } from "./codeeditor.js";
import { SettingsForm } from "./controls.js";
import { el } from "./page.js";
import { OVERLAYS } from "./rigs.js";
import { fieldOf, parseNumber, toPatch } from "./schema.js";

/** Show `why` under `input` in its row (null: clear it), and mark the input. */
function flag(input, why) {
  input.classList.toggle("bad", Boolean(why));
  const row = input.closest("label") ?? input.parentElement;
  let note = row.querySelector(":scope > .why");
  if (!why) {
    note?.remove();
    return;
  }
  note ??= row.appendChild(el("small", { class: "why" }));
  note.textContent = why;
}

/** Why an answer field's text breaks its JSON Schema property (the server's parse_answer), or null. */
function answerRefusal(prop, text, required) {
  if (text.trim() === "") return required ? "missing" : null;
  if (prop.enum) return prop.enum.includes(text) ? null : `must be one of ${prop.enum.join(", ")}`;
  const n = parseNumber(text);
  if (!Number.isFinite(n)) return "not a number";
  if (prop.type === "integer" && !Number.isInteger(n)) return "must be a whole number";
  if (prop.minimum !== undefined && n < prop.minimum) return `must be at least ${prop.minimum}`;
  if (prop.maximum !== undefined && n > prop.maximum) return `must be at most ${prop.maximum}`;
  return null;
}

const sameValue = (a, b) => (typeof a === "number" && typeof b === "number"
  ? Math.abs(a - b) <= 1e-9 * Math.max(Math.abs(a), Math.abs(b)) : JSON.stringify(a) === JSON.stringify(b));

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

  /** Every field by its property's rule, each marked with its reason: [{field, label, why}]. */
  check() {
    const required = new Set(this.schema.required ?? []);
    const problems = [];
    for (const [name, { prop, input }] of this.inputs) {
      const why = answerRefusal(prop, input.value, required.has(name));
      flag(input, why);
      if (why) problems.push({ field: name, label: prop.title || name, why });
    }
    return problems;
  }

  /** The answer as typed (check() has read every field by the server's rule). */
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

/**
 * A setup task's settings. The form follows the student's rig (what they tune there is what they submit)
 * except in the fields they edit here; what then differs from the rig is listed, with "copy from my rig".
 */
class SetupFields {
  constructor(box, schema, prefix, rigInfo, bench) {
    this.bench = bench;
    /** The paths the student edited in this form: the rig's changes no longer overwrite them. */
    this.edited = new Set();
    const settings = Object.values(schema.properties.setup["x-settings"]);
    const overlay = OVERLAYS[rigInfo?.rig] ?? {};
    // Every setting the task allows is shown: the task's own run decides the controller (say AFC), which the
    // student's bench may not have chosen, so "applies when controller.kind is afc" must not hide it here.
    const fields = settings.map((s) => ({ ...fieldOf(s, rigInfo?.loop_unit, overlay), when: () => true }));
    this.keys = fields.map((f) => f.key);
    const form = el("div", { class: "settings setup-fields" });
    const copy = el("button", { type: "button", class: "quiet copy", text: "copy from my rig",
      title: "Put the values your lab rig uses now into this form", onclick: () => this.copyFromRig() });
    this.diff = el("span", { class: "rig-diff" });
    box.append(el("p", { class: "hint", text: "The grader re-runs these settings on your own rig variant, also in " +
      "runs you have not seen. They follow your rig until you edit them here." }),
    el("p", { class: "hint rig-diff-row" }, this.diff, " ", copy), form);
    this.form = new SettingsForm(form, [{ title: "Your settings", open: true, fields }], rigInfo?.rig,
      (keys) => this.edit(keys), { idPrefix: prefix });
    // Typing marks a field edited at once (its change event comes only when it loses focus).
    form.addEventListener("input", (event) => { if (event.target.name) this.edit([event.target.name]); });
    this.copyFromRig();
  }

  edit(keys) {
    for (const k of keys) if (this.keys.includes(k)) this.edited.add(k);
    this.showDiff();
  }

  rigValues() {
    return this.bench?.values?.() ?? null;
  }

  /** Everything from the rig again: the form follows it in every field. */
  copyFromRig() {
    this.edited.clear();
    this.follow();
  }

  /** The rig's values in the fields the student has not edited here. */
  follow() {
    const rig = this.rigValues();
    if (rig) this.form.load(Object.fromEntries(this.keys.filter((k) => !this.edited.has(k) && k in rig)
      .map((k) => [k, rig[k]])));
    this.showDiff();
  }

  /** "Same as your rig", or each field that differs: "Kp 5 (your rig: 2)". */
  showDiff() {
    const rig = this.rigValues();
    if (!rig) {
      this.diff.textContent = "";
      return;
    }
    const { values, refused } = this.form.typed();
    const bad = new Set(refused.map((r) => r.key));
    const differs = [];
    for (const { field, row } of this.form.rows.values()) {
      const k = field.key;
      if (!(k in rig) || (!bad.has(k) && sameValue(values[k], rig[k]))) continue;
      const input = row.querySelector("input:not([type=range]), select, textarea");
      const unit = field.unit ? ` ${field.unit(rig)}` : "";
      const shownRig = typeof rig[k] === "number" ? `${+(rig[k] / (field.scale ?? 1)).toPrecision(6)}${unit}`
        : String(rig[k]);
      differs.push(`${field.label} ${field.type === "check" ? values[k] : input?.value ?? values[k]} (your rig: ${shownRig.trim()})`);
    }
    this.diff.className = differs.length ? "rig-diff differs" : "rig-diff";
    this.diff.textContent = differs.length ? `Differs from your rig: ${differs.join("; ")}.` : "Same as your rig.";
  }

  /** Each setting's text by its declaration (the rig's rule, the server's): [{field, label, why}]. */
  check() {
    const { refused } = this.form.typed();
    const bad = new Map(refused.map((r) => [r.key, r.why]));
    for (const key of this.keys) this.form.flag(key, bad.get(key) ?? null);
    return refused.map((r) => ({ field: `setup.${r.key}`, label: r.label, why: r.why }));
  }

  /** The settings as the form shows them; a field that does not read is an error, never an earlier value. */
  value() {
    const { values, refused } = this.form.typed();
    if (refused.length) throw new Error(`${refused[0].label}: ${refused[0].why}`);
    return toPatch(values, this.keys);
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

  /** The window by the server's rules (window_recording, parse_window), each field marked with its reason. */
  check() {
    const s = this.chosen();
    const seconds = (text) => (text.trim() === "" ? { why: "missing" }
      : Number.isFinite(parseNumber(text)) ? { value: parseNumber(text) } : { why: "not a number" });
    const start = seconds(this.start.value);
    const end = seconds(this.end.value);
    if (start.why === undefined && start.value < 0) start.why = "must be at least 0 s";
    if (s && start.why === undefined && end.why === undefined) {
      const [from, to] = [Math.round(start.value / s.sample_period_s), Math.round(end.value / s.sample_period_s)];
      // The grader measures the window from its first sample's time to its last's, as the server does.
      const span = (to - 1 - from) * s.sample_period_s;
      const least = this.schema["x-min-duration-s"] ?? 0;
      if (to > s.samples) end.why = `only ${(s.samples * s.sample_period_s).toFixed(3)} s are recorded`;
      else if (to <= from) end.why = "must be after From";
      else if (span < least) end.why = `the window must be at least ${least} s long`;
    }
    const recording = s ? null : "nothing recorded yet: run the rig first";
    flag(this.recording, recording);
    flag(this.start, start.why ?? null);
    flag(this.end, end.why ?? null);
    return [{ field: "session_id", label: "Recording", why: recording }, { field: "from_index", label: "From", why: start.why },
      { field: "to_index", label: "To", why: end.why }].filter((p) => p.why);
  }

  /** {session_id, from_index, to_index}: the seconds typed as sample indices of the recording (to: one past). */
  value() {
    const dt = this.chosen()?.sample_period_s ?? 1e-3;
    return { session_id: this.recording.value, from_index: Math.round(parseNumber(this.start.value) / dt),
      to_index: Math.round(parseNumber(this.end.value) / dt) };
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
    this.prop = prop;
    this.editor = codeEditor(box, { id: `${prefix}-code`, value: controllerTemplate(prop["x-params"]),
      label: prop.title });
  }

  /** What the server's parse_code refuses; whether it compiles is the sandbox's to find. */
  check() {
    const code = this.editor.value();
    const bytes = new TextEncoder().encode(code).length;
    const why = code.trim() === "" ? "must be the text of your controller"
      : this.prop.maxLength && bytes > this.prop.maxLength ? `longer than ${Math.floor(this.prop.maxLength / 1024)} KiB`
        : null;
    this.mark(why ? "code" : null, null);
    return why ? [{ field: "code", label: this.prop.title || "code", why }] : [];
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
 * by path, `recordings()` their sessions. Returns {kind, check(), value(), mark(field), refresh(), follow()}:
 * check() before value(), and send nothing while it lists a problem.
 */
export function answerForm(box, schema, prefix, rigInfo, bench) {
  const kind = kindOf(schema);
  const fields = kind === "setup" ? new SetupFields(box, schema, prefix, rigInfo, bench)
    : kind === "window" ? new WindowFields(box, schema, prefix, bench)
      : kind === "code" ? new CodeFields(box, schema, prefix) : new AnswerFields(box, schema, prefix);
  return { kind, value: () => fields.value(), check: () => fields.check(), mark: (f, line) => fields.mark(f, line),
    refresh: () => fields.refresh?.(), follow: () => fields.follow?.(), fields };
}
