// The settings form: built from schema.js, each number a slider plus a number
// field with its unit; reports which body sections changed.

import { defaults } from "./schema.js";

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

const labelText = (field, values) => (typeof field.label === "function" ? field.label(values) : field.label);
const unitText = (field, values) => (typeof field.unit === "function" ? field.unit(values) : field.unit ?? "");
const idOf = (key) => `f-${key.replaceAll(".", "-")}`;

export class SettingsForm {
  /** `onChange(sections, values)` is called once per edit, with the body sections it touches. */
  constructor(form, groups, rig, onChange) {
    this.form = form;
    this.groups = groups;
    this.onChange = onChange;
    this.values = { ...defaults(groups), rig };
    this.rows = new Map();
    this.build();
    this.refresh();
  }

  build() {
    this.form.replaceChildren();
    for (const group of this.groups) {
      const details = el("details", { open: "" }, el("summary", { text: group.title }));
      for (const field of group.fields) details.append(this.row(field));
      this.form.append(details);
    }
  }

  row(field) {
    const id = idOf(field.key);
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
    } else {
      const lo = field.lo ?? field.min;
      const hi = field.hi ?? field.max;
      const slider = el("input", { min: lo, max: hi, step: field.step, type: "range", tabindex: "-1",
        "aria-hidden": "true" });
      const number = el("input", { id, type: "number", name: field.key, inputmode: "decimal", step: field.step });
      if (Number.isFinite(field.min)) number.min = field.min;
      if (Number.isFinite(field.max)) number.max = field.max;
      slider.value = number.value = field.value;
      slider.addEventListener("input", () => {
        number.value = slider.value;
        this.set(field, Number(slider.value));
      });
      number.addEventListener("change", () => {
        const value = Number(number.value);
        if (number.value.trim() === "" || !Number.isFinite(value) || value < field.min || value > field.max) {
          row.classList.add("invalid");
          row.title = `${labelText(field, this.values)} must be a number from ${field.min} to ${field.max} ${unitText(field, this.values)}`;
          this.onInvalid?.(row.title);
          return;
        }
        row.classList.remove("invalid");
        row.title = "";
        slider.value = number.value;
        this.set(field, value);
      });
      row = el("label", { class: "field", for: id }, el("span", { class: "name" }), slider, number,
        el("span", { class: "unit" }));
    }
    this.rows.set(field.key, { field, row });
    return row;
  }

  set(field, value) {
    this.values[field.key] = value;
    this.refresh();
    const top = field.key.split(".")[0];
    this.onChange([top], this.values);
  }

  /** Put values (e.g. a session's saved settings) into the form without reporting a change. */
  load(values) {
    Object.assign(this.values, values);
    for (const { field, row } of this.rows.values()) {
      const value = this.values[field.key];
      if (value === undefined) continue;
      const input = row.querySelector(`#${CSS.escape(idOf(field.key))}`);
      if (field.type === "check") input.checked = Boolean(value);
      else input.value = value;
      const slider = row.querySelector("input[type=range]");
      if (slider) slider.value = value;
    }
    this.refresh();
  }

  /** Show only the fields that apply, with units that follow the loop. */
  refresh() {
    for (const { field, row } of this.rows.values()) {
      row.hidden = field.when ? !field.when(this.values) : false;
      const name = row.querySelector(".name");
      if (name) name.textContent = labelText(field, this.values);
      if (field.help) row.title = row.title || field.help;
      const unit = row.querySelector(".unit");
      if (unit) unit.textContent = unitText(field, this.values);
    }
  }
}
