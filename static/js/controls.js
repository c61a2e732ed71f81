// The settings form: built from schema.js's fields (the server's declarations),
// each number a slider plus a number field with its unit; reports which
// settings changed, by path. Values are held in SI; a field may display a
// scaled unit (the period in ms). Given a session (the `apply` option), it sends
// each edit to that session's rig itself, by path, and says whether it took.

import { describe, patch } from "./api.js";
import { parseNumber, parsePoints, readTyped, refusal } from "./schema.js";

/** Edits within this time go to the rig as one change (a slider dragged sends a few, not hundreds). */
const APPLY_DELAY_MS = 250;

const el = (tag, attrs = {}, ...children) => {
  const node = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (k === "class") node.className = v;
    else if (k === "text") node.textContent = v;
    else node.setAttribute(k, v);
  }
  node.append(...children);
  return node;
};

const idOf = (key, prefix = "f") => `${prefix}-${key.replaceAll(".", "-")}`;
const shown = (field, si) => (typeof si === "number" && field.scale !== 1 ? +(si / field.scale).toPrecision(12) : si);
const pointsText = (points) => (points ?? []).map(([t, v]) => `${t}, ${v}`).join("\n");

export class SettingsForm {
  /**
   * `onChange(keys, values)` is called once per edit with the paths it changed. Options: `idPrefix` for
   * the fields' ids (two forms on one page), `fixed` the paths a lab sheet fixes (shown, not editable),
   * `apply` to send each edit to a rig: `{ session: () => id, status: element, onApplied(session, keys),
   * onError(message) }` (the status reads "…", "Applied ✓" or "Not applied: why").
   */
  constructor(form, groups, rig, onChange, { idPrefix = "f", fixed = [], own = [], apply = null } = {}) {
    this.form = form;
    this.idPrefix = idPrefix;
    this.fixed = new Set(fixed);
    /** Paths a lab draws for each student (their variant): locked too, and their values not shown. */
    this.own = new Set(own);
    this.groups = groups;
    this.rig = rig;
    this.onChange = onChange;
    this.apply = apply;
    this.pending = new Set();
    this.values = Object.fromEntries(groups.flatMap((g) => g.fields).map((f) => [f.key, f.value]));
    this.rows = new Map();
    this.build();
    this.refresh();
  }

  build() {
    this.form.replaceChildren();
    for (const group of this.groups) {
      const details = el("details", group.open ? { open: "" } : {}, el("summary", { text: group.title }));
      for (const field of group.fields) details.append(this.row(field));
      this.form.append(details);
    }
  }

  row(field) {
    const id = idOf(field.key, this.idPrefix);
    let row;
    if (field.type === "select") {
      const select = el("select", { id, name: field.key });
      for (const [value, label] of field.options) select.append(el("option", { value, text: label }));
      select.value = field.value;
      select.addEventListener("change", () => this.set(field, select.value));
      row = el("label", { class: "field", for: id }, el("span", { class: "name" }), select);
    } else if (field.type === "check") {
      const box = el("input", { id, type: "checkbox", name: field.key });
      box.checked = Boolean(field.value);
      box.addEventListener("change", () => this.set(field, box.checked));
      row = el("label", { class: "field check", for: id }, el("span", {}, box, ` ${field.label}`));
    } else if (field.type === "points") {
      const area = el("textarea", { id, name: field.key, rows: "3", placeholder: "t, value — one point a line" });
      area.value = pointsText(field.value);
      area.addEventListener("change", () => {
        const points = parsePoints(area.value);
        if (!points || points.length > field.maxItems) {
          this.refuse(row, field, `${field.key}: one "t, value" pair a line, at most ${field.maxItems}`);
          // A rig keeps its value, so the field shows it again; a draft (a task's form) keeps what was typed.
          if (this.apply) area.value = pointsText(this.values[field.key]);
          return;
        }
        this.accept(row);
        this.set(field, points);
      });
      row = el("label", { class: "field points", for: id }, el("span", { class: "name" }), area,
        el("span", { class: "unit" }));
    } else {
      const slider = el("input", { min: shown(field, field.lo), max: shown(field, field.hi), step: "any",
        type: "range", tabindex: "-1", "aria-hidden": "true" });
      // Text, not type=number: a browser's number field silently drops "2,5"; we read it as 2.5.
      const number = el("input", { id, type: "text", name: field.key, inputmode: "decimal", autocomplete: "off" });
      slider.value = number.value = shown(field, field.value);
      slider.addEventListener("input", () => {
        number.value = slider.value;
        const value = Number(slider.value) * field.scale;
        this.set(field, field.integer ? Math.round(value) : value);
      });
      number.addEventListener("change", () => {
        const value = parseNumber(number.value) * field.scale;
        const why = refusal(field, value, this.values);
        if (why) {
          this.refuse(row, field, why);
          if (this.apply) number.value = shown(field, this.values[field.key]);
          return;
        }
        this.accept(row);
        number.value = shown(field, value);
        slider.value = number.value;
        this.set(field, value);
      });
      row = el("label", { class: "field", for: id }, el("span", { class: "name" }), slider, number,
        el("span", { class: "unit" }));
    }
    if (field.note) row.append(el("small", { class: "note", text: field.note }));
    if (this.fixed.has(field.key) || this.own.has(field.key)) {
      for (const input of row.querySelectorAll("input, select, textarea")) input.disabled = true;
      row.classList.add("fixed");
      const own = this.own.has(field.key);
      if (own) {
        for (const input of row.querySelectorAll("input")) input.value = "";
        const slider = row.querySelector("input[type=range]");
        if (slider) slider.hidden = true;  // at the declared default, it would mislead
      }
      row.append(el("small", { class: "note fixed-note",
        text: own ? "your rig's own value: measure it" : "fixed by the lab sheet" }));
    }
    this.rows.set(field.key, { field, row });
    return row;
  }

  /**
   * The rows whose path passes `test` shown as not in use, with `why` above them (null: in use again):
   * the built-in controller's gains while the student's own code drives the rig. Fixed rows stay fixed.
   */
  supersede(test, why) {
    const groups = new Set();
    for (const { field, row } of this.rows.values()) {
      if (!test(field.key) || this.fixed.has(field.key) || this.own.has(field.key)) continue;
      for (const input of row.querySelectorAll("input, select, textarea")) input.disabled = Boolean(why);
      row.classList.toggle("superseded", Boolean(why));
      groups.add(row.closest("details"));
    }
    for (const details of groups) {
      details.querySelector(".superseded-note")?.remove();
      if (why) details.querySelector("summary").after(el("p", { class: "hint superseded-note", text: why }));
    }
  }

  /** A value the rig cannot take: say why, and show the value it keeps using. A draft (no rig) is marked only:
   * its reason is written under it when it is checked, since a line added as the field loses focus would move
   * the Submit button from under the pointer that is pressing it. */
  refuse(row, field, why) {
    if (!this.apply) {
      row.classList.add("invalid");
      row.title = `${field.label}: ${why.replace(`${field.key}: `, "")}`;
      return;
    }
    const inForce = this.values[field.key];
    const kept = field.type === "points" ? `${(inForce ?? []).length} points`
      : `${shown(field, inForce)} ${field.unit(this.values)}`.trim();
    row.classList.add("invalid");
    row.title = `${why}. The rig keeps ${kept}.`;
    this.onInvalid?.(row.title);
    if (this.apply) this.status(`Not applied: ${field.label}: ${why}; the rig keeps ${kept}`, true);
  }

  accept(row) {
    row.classList.remove("invalid");
    row.title = "";
    row.querySelector(".why")?.remove();
  }

  /** Mark the field at `key` refused, `why` shown under it (null: clear the mark). */
  flag(key, why) {
    const found = this.rows.get(key);
    if (!found) return;
    this.accept(found.row);
    if (!why) return;
    found.row.classList.add("invalid");
    found.row.title = `${found.field.label}: ${why}`;
    found.row.append(el("small", { class: "note why", text: why }));
  }

  /**
   * The form as it reads now, every editable field's text parsed by its declaration's rule (never the last
   * value it took): `{values, refused: [{key, label, why}]}`. What a task's form submits.
   */
  typed() {
    const values = { ...this.values };
    const refused = [];
    for (const { field, row } of this.rows.values()) {
      if (row.hidden || this.fixed.has(field.key) || this.own.has(field.key)) continue;
      const input = row.querySelector(`#${CSS.escape(idOf(field.key, this.idPrefix))}`);
      if (field.type === "number") {
        const read = readTyped(field, input.value, values);
        if (read.why) refused.push({ key: field.key, label: field.label, why: read.why });
        else values[field.key] = read.value;
      } else if (field.type === "points") {
        const points = parsePoints(input.value);
        if (!points || points.length > field.maxItems) {
          refused.push({ key: field.key, label: field.label,
            why: `one "t, value" pair a line, at most ${field.maxItems}` });
        } else values[field.key] = points;
      } else if (field.type === "check") values[field.key] = input.checked;
      else values[field.key] = input.value;
    }
    return { values, refused };
  }

  set(field, value) {
    this.values[field.key] = value;
    this.refresh();
    this.onChange([field.key], this.values);
    if (this.apply) this.queue([field.key]);
  }

  status(text, bad = false) {
    if (!this.apply?.status) return;
    this.apply.status.textContent = text;
    this.apply.status.className = bad ? "apply bad" : "apply";
  }

  queue(keys) {
    for (const k of keys) this.pending.add(k);
    clearTimeout(this.timer);
    this.status("…");
    this.timer = setTimeout(() => this.send(), APPLY_DELAY_MS);
  }

  /** The edits not yet sent, to the session's rig; the server's refusal is shown, the form kept. */
  async send() {
    const id = this.apply.session();
    if (!id) return;
    const keys = [...this.pending];
    this.pending.clear();
    try {
      const session = await patch(`/sessions/${encodeURIComponent(id)}`, { setup: this.byPath(keys) });
      this.status("Applied ✓");
      this.apply.onApplied?.(session, keys);
    } catch (error) {
      this.status(`Not applied: ${describe(error)}`, true);
      this.apply.onError?.(`Not applied: ${describe(error)}`);
    }
  }

  /** The settings at `keys` by their paths, as the API takes a setup: {"controller.pid.kp": 12}. */
  byPath(keys) {
    const set = keys.filter((key) => this.values[key] !== undefined);
    return Object.fromEntries(set.map((key) => [key, this.values[key]]));
  }

  /** Put values (a session's setup, by path, SI) into the form without reporting a change; other fields keep
   * what they show (a task's form keeps the student's edits while it follows the rig). */
  load(values) {
    Object.assign(this.values, values);
    for (const { field, row } of this.rows.values()) {
      const value = values[field.key];
      if (value === undefined || this.own.has(field.key)) continue;
      const input = row.querySelector(`#${CSS.escape(idOf(field.key, this.idPrefix))}`);
      if (field.type === "check") input.checked = Boolean(value);
      else if (field.type === "points") input.value = pointsText(value);
      else input.value = shown(field, value);
      const slider = row.querySelector("input[type=range]");
      if (slider) slider.value = shown(field, value);
      this.accept(row);
    }
    this.refresh();
  }

  /** Show only the fields that apply, with units that follow the loop. */
  refresh() {
    for (const { field, row } of this.rows.values()) {
      row.hidden = !field.when(this.values);
      const name = row.querySelector(".name");
      if (name) name.textContent = field.label;
      if (!row.classList.contains("invalid")) row.title = field.help;
      const unit = row.querySelector(".unit");
      if (unit) unit.textContent = field.unit(this.values);
    }
  }
}
