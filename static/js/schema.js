// The bench's settings form as data, derived from the server's declarations
// (GET /api/v1/rigs: every setting's path, kind, default, unit, valid range,
// slider range, label and when it applies). Nothing here types a default, a
// range or a unit: the overlay in rigs.js only orders, groups and explains.

import { OVERLAYS } from "./rigs.js";

/** What `{loop}` in a unit stands for, by the rig's rule (the same one the server applies). */
export function loopUnit(rule, values) {
  for (const { path, units } of rule?.rules ?? []) {
    const hit = units[String(values[path])];
    if (hit !== undefined) return hit;
  }
  return rule?.otherwise ?? "";
}

const applies = (when) => (values) => (when ?? []).every((w) => w.in.includes(values[w.path]));

function groupOf(path, groups) {
  let best = -1;
  let bestLen = -1;
  groups.forEach((g, i) => {
    for (const prefix of g.paths) {
      const hit = path === prefix || path.startsWith(`${prefix}.`);
      if (hit && prefix.length > bestLen) {
        best = i;
        bestLen = prefix.length;
      }
    }
  });
  return best;
}

/** One form field from one declared setting, with the overlay's display scale. */
export function fieldOf(setting, rule, overlay = {}) {
  const show = overlay.display?.[setting.path] ?? {};
  const scale = show.scale ?? 1;
  const kind = { choice: "select", bool: "check", points: "points" }[setting.kind] ?? "number";
  const field = {
    key: setting.path,
    label: setting.label,
    help: [setting.description, overlay.notes?.[setting.path]].filter(Boolean).join(" "),
    note: overlay.notes?.[setting.path],
    type: kind,
    value: setting.default,
    when: applies(setting.when),
    scale,
    siUnit: (values) => (setting.unit_template
      ? setting.unit_template.replaceAll("{loop}", loopUnit(rule, values)) : setting.unit),
  };
  field.unit = (values) => show.unit ?? field.siUnit(values);
  if (kind === "select") field.options = setting.choices;
  if (kind === "number") {
    Object.assign(field, {
      integer: setting.kind === "int",
      min: setting.minimum, max: setting.maximum,
      exclusiveMin: setting.exclusive_minimum, exclusiveMax: setting.exclusive_maximum,
      lo: setting.slider[0], hi: setting.slider[1],
      step: setting.step ?? (setting.kind === "int" ? 1 : "any"),
    });
  }
  if (kind === "points") field.maxItems = setting.max_items;
  return field;
}

/** The form's groups for a rig from its RigPublic, in the overlay's order. */
export function groupsFor(rig) {
  const overlay = OVERLAYS[rig.rig] ?? { groups: [{ title: "Settings", paths: [""] }] };
  const groups = overlay.groups.map((g) => ({ title: g.title, open: g.open !== false, fields: [] }));
  const loose = [];
  for (const setting of rig.settings) {
    if (overlay.hidden?.includes(setting.path)) continue;
    const i = groupOf(setting.path, overlay.groups);
    (i >= 0 ? groups[i].fields : loose).push(fieldOf(setting, rig.loop_unit, overlay));
  }
  if (loose.length) groups.push({ title: "Other settings", open: false, fields: loose });
  return groups.filter((g) => g.fields.length);
}

/** The form's values from a session's nested setup, by path. */
export function flatten(value, prefix = "", out = {}) {
  if (value && typeof value === "object" && !Array.isArray(value)) {
    for (const [k, v] of Object.entries(value)) flatten(v, prefix ? `${prefix}.${k}` : k, out);
  } else {
    out[prefix] = value;
  }
  return out;
}

function put(target, path, value) {
  const parts = path.split(".");
  let node = target;
  for (const p of parts.slice(0, -1)) node = node[p] ??= {};
  node[parts[parts.length - 1]] = value;
}

/** A lab task's setup answer, nested, from the settings at `keys` (SI values, by path). */
export function toPatch(values, keys) {
  const setup = {};
  for (const key of keys) if (values[key] !== undefined) put(setup, key, values[key]);
  return { setup };
}

/** Parse what a student typed: a decimal comma is a decimal point ("2,5" is 2.5). */
export function parseNumber(text) {
  const t = String(text).trim().replace(/\s/g, "");
  if (t === "" || !/^[-+]?(\d+([.,]\d*)?|[.,]\d+)(e[-+]?\d+)?$/i.test(t)) return NaN;
  return Number(t.replace(",", "."));
}

/** Why the field refuses `value` (SI), by the declaration's rule (the server's); null if it takes it. */
export function refusal(field, value, values) {
  if (!Number.isFinite(value)) return `${field.key}: must be a number`;
  if (field.integer && !Number.isInteger(value)) return `${field.key}: must be a whole number`;
  const low = field.exclusiveMin ? value <= field.min : value < field.min;
  const high = field.exclusiveMax ? value >= field.max : value > field.max;
  if (!low && !high) return null;
  const range = `${field.exclusiveMin ? "(" : "["}${field.min}, ${field.max}${field.exclusiveMax ? ")" : "]"}`;
  return `${field.key}: must be in ${range} ${field.siUnit(values)}`.trim();
}

/**
 * What the student typed in a number field, read by the declaration's rule: `{value}` (SI), or `{why}` —
 * "missing", "not a number", "must be in [0, 1000]" — without the path (the form shows the field's label).
 */
export function readTyped(field, text, values) {
  if (String(text).trim() === "") return { why: "missing" };
  const n = parseNumber(text);
  if (!Number.isFinite(n)) return { why: "not a number" };
  const value = n * (field.scale ?? 1);
  const why = refusal(field, value, values);
  return why ? { why: why.replace(`${field.key}: `, "") } : { value };
}

/** Table points typed one per line as "t, value" (or "t value"). */
export function parsePoints(text) {
  const points = [];
  for (const line of String(text).split(/[\n;]+/)) {
    if (!line.trim()) continue;
    const parts = line.trim().split(/[\s,]+/).filter(Boolean).map(Number);
    if (parts.length !== 2 || !parts.every(Number.isFinite)) return null;
    points.push(parts);
  }
  return points;
}
