// The bench's settings as data: what each control is, its unit and range, and
// where it goes in the PATCH /sessions/{id} body. Keys are dotted body paths.

const loopUnit = (v) => (v["controller.loop"] === "position" ? "rad" : "rad/s");
const isKind = (...kinds) => (v) => kinds.includes(v["controller.kind"]);
const refIs = (...kinds) => (v) => kinds.includes(v["reference.kind"]);
const profileIs = (...kinds) => (v) => kinds.includes(v["load.kind"]);
const fractional = (v) => v.rig !== "dynamic";

export const GROUPS = [
  {
    title: "Controller",
    fields: [
      { key: "controller.kind", label: "Law", type: "select", value: "pid",
        options: [["open_loop", "Open loop (u = reference, V)"], ["pid", "PID"], ["afc", "PID + adaptive feedforward (AFC)"],
          ["rc", "PID + repetitive (RC)"], ["acfc", "PD + friction compensation (ACFC)"],
          ["spalc", "Spatial learning (SPALC)"], ["smc", "Sliding mode (SMC)"]] },
      { key: "controller.loop", label: "Loop", type: "select", value: "velocity",
        options: [["velocity", "Velocity (rad/s)"], ["position", "Position (rad)"]] },
      { key: "controller.kp", label: "Kp", min: 0, max: 50, step: 0.1, value: 12,
        unit: (v) => `V per ${loopUnit(v)}`, when: isKind("pid", "afc", "rc", "acfc") },
      { key: "controller.ki", label: "Ki", min: 0, max: 50, step: 0.1, value: 4,
        unit: (v) => `V per ${loopUnit(v)}·s`, when: isKind("pid", "afc", "rc", "acfc") },
      { key: "controller.kd", label: "Kd", min: 0, max: 20, step: 0.05, value: 4,
        unit: (v) => `V·s per ${loopUnit(v)}`, when: isKind("pid", "afc", "rc", "acfc") },
      { key: "controller.derivative_filter_rad_s", label: "D filter N", min: 1, max: 500, step: 1, value: 20,
        unit: "rad/s", when: isKind("pid", "afc", "rc", "acfc") },
      { key: "controller.u_max_v", label: "u limit", min: 0.5, max: 10, step: 0.5, value: 10, unit: "± V",
        mirror: "controller.u_min_v", when: isKind("pid", "afc", "rc", "acfc") },
      { key: "controller.afc.omega_rad_s", label: "AFC ω₁", min: 0.1, max: 20, step: 0.1, value: 2, unit: "rad/s",
        when: isKind("afc") },
      { key: "controller.afc.gain", label: "AFC gain g", min: 0, max: 50, step: 0.5, value: 10, unit: "",
        when: isKind("afc") },
      { key: "controller.rc.period_s", label: "RC period", min: 0.1, max: 60, step: 0.1, value: 20, unit: "s",
        when: isKind("rc") },
      { key: "controller.rc.cutoff_rad_s", label: "RC ωc", min: 0.5, max: 50, step: 0.5, value: 8, unit: "rad/s",
        when: isKind("rc") },
      { key: "controller.acfc.k", label: "ACFC k", min: 0.5, max: 50, step: 0.5, value: 10, unit: "", when: isKind("acfc") },
      { key: "controller.acfc.mu", label: "ACFC μ", min: 1, max: 3, step: 0.1, value: 1, unit: "", when: isKind("acfc") },
      { key: "controller.spalc.alpha", label: "α", min: 0.1, max: 20, step: 0.1, value: 3, unit: "1/s", when: isKind("spalc") },
      { key: "controller.spalc.lam", label: "λ", min: 0.1, max: 20, step: 0.1, value: 3, unit: "1/s", when: isKind("spalc") },
      { key: "controller.spalc.gain", label: "K", min: 0, max: 20, step: 0.1, value: 3, unit: "V·s/rad",
        when: isKind("spalc") },
      { key: "controller.smc.law", label: "SMC law", type: "select", value: "switching",
        options: [["switching", "1: u = −k sgn(s)"], ["reduced", "2: −kv·ω + kc·cos θ − ks sgn(s)"],
          ["boundary_layer", "3: as 2, sat(s/φ) for sgn"]], when: isKind("smc") },
      { key: "controller.smc.k", label: "SMC k", min: 0, max: 10, step: 0.1, value: 4, unit: "V",
        when: (v) => isKind("smc")(v) && v["controller.smc.law"] === "switching" },
      { key: "controller.smc.ks", label: "SMC ks", min: 0, max: 10, step: 0.1, value: 2, unit: "V",
        when: (v) => isKind("smc")(v) && v["controller.smc.law"] !== "switching" },
      { key: "controller.smc.a1", label: "SMC a₁", min: 0.1, max: 10, step: 0.1, value: 1, unit: "1/s", when: isKind("smc") },
    ],
  },
  {
    title: "Reference",
    fields: [
      { key: "reference.kind", label: "Shape", type: "select", value: "step",
        options: [["step", "Step"], ["square", "Square"], ["sine", "Sine"], ["ramp", "Ramp"], ["chirp", "Chirp"],
          ["constant", "Constant"]] },
      { key: "reference.offset", label: (v) => (refIs("step", "square")(v) ? "Before / low" : "Offset"),
        min: -20, max: 20, step: 0.1, value: 0, unit: loopUnit },
      { key: "reference.amplitude", label: (v) => (refIs("step", "constant")(v) ? "Setpoint" : "Amplitude"),
        min: -20, max: 20, step: 0.1, value: 6, unit: loopUnit,
        help: "A step goes from the offset to offset + this; a square adds it for the duty part of each period.",
        when: refIs("step", "square", "sine", "chirp", "constant") },
      { key: "reference.start_s", label: "At", min: 0, max: 30, step: 0.1, value: 0.5, unit: "s",
        when: refIs("step", "ramp", "chirp") },
      { key: "reference.period_s", label: "Period", min: 0.1, max: 60, step: 0.1, value: 4, unit: "s",
        when: refIs("square") },
      { key: "reference.duty", label: "Duty", min: 0.05, max: 0.95, step: 0.05, value: 0.5, unit: "", when: refIs("square") },
      { key: "reference.omega_rad_s", label: (v) => (refIs("chirp")(v) ? "ω start" : "ω"), min: 0, max: 50, step: 0.1,
        value: 2, unit: "rad/s", when: refIs("sine", "chirp") },
      { key: "reference.omega1_rad_s", label: "ω end", min: 0, max: 100, step: 0.5, value: 20, unit: "rad/s",
        when: refIs("chirp") },
      { key: "reference.duration_s", label: "Sweep time", min: 0.5, max: 120, step: 0.5, value: 20, unit: "s",
        when: refIs("chirp") },
      { key: "reference.slope_per_s", label: "Slope", min: -10, max: 10, step: 0.1, value: 1,
        unit: (v) => `${loopUnit(v)}/s`, when: refIs("ramp") },
    ],
  },
  {
    title: "Brake and load",
    fields: [
      { key: "load.kind", label: "Brake load", type: "select", value: "constant",
        options: [["constant", "Constant"], ["sine", "Offset + sine"], ["step", "Step"], ["square", "Square"]] },
      { key: "load.offset", label: "Level", min: -5, max: 5, step: 0.05, value: 0, unit: "V (motor-volt equiv.)" },
      { key: "load.amplitude", label: (v) => (profileIs("sine")(v) ? "Amplitude" : "Step by"),
        min: -5, max: 5, step: 0.05, value: 2, unit: "V (motor-volt equiv.)", when: profileIs("sine", "step", "square") },
      { key: "load.omega_rad_s", label: "ω", min: 0, max: 50, step: 0.1, value: 2, unit: "rad/s",
        when: profileIs("sine") },
      { key: "load.start_s", label: "At", min: 0, max: 30, step: 0.1, value: 2, unit: "s", when: profileIs("step") },
      { key: "load.period_s", label: "Period", min: 0.1, max: 60, step: 0.1, value: 4, unit: "s",
        when: profileIs("square") },
      { key: "load.brake_mode", label: "Brake", type: "select", value: "emulated",
        options: [["emulated", "Emulated (signed load, can drive)"], ["physical", "Physical (only resists motion)"]] },
      { key: "load.friction.kind", label: "Friction", type: "select", value: "none",
        options: [["none", "None"], ["paper", "Paper 001 eq. 11"], ["coulomb_viscous", "Coulomb + viscous"],
          ["stribeck", "Stribeck"]] },
      { key: "load.friction.a", label: "Friction a", min: 0, max: 5, step: 0.05, value: 1.2, unit: "V",
        when: (v) => v["load.friction.kind"] !== "none" },
      { key: "load.pendulum.gain_v", label: "Pendulum", min: 0, max: 5, step: 0.05, value: 0, unit: "V at 90°" },
      { key: "load.pendulum.offset_rad", label: "Pend. offset", min: -3.14, max: 3.14, step: 0.01, value: 0, unit: "rad",
        when: (v) => Number(v["load.pendulum.gain_v"]) > 0 },
    ],
  },
  {
    title: "Sampling and sensors",
    fields: [
      { key: "sample_period_s", label: "Period", min: 0.1, max: 20, step: 0.1, value: 1, unit: "ms", scale: 1e-3 },
      { key: "sensors.velocity_source", label: "Velocity", type: "select", value: "tach",
        options: [["tach", "Tachometer"], ["encoder", "Encoder difference"], ["ideal", "Ideal (true ω)"]], when: fractional },
      { key: "sensors.velocity_window", label: "Diff. window", min: 1, max: 64, step: 1, value: 10, unit: "samples",
        when: (v) => v["sensors.velocity_source"] === "encoder" },
      { key: "sensors.quantisation", label: "Quantise DAQ and encoder", type: "check", value: true },
      { key: "sensors.encoder_lines", label: "Encoder lines", min: 16, max: 4096, step: 16, value: 1024, unit: "×4 counts/rev",
        when: (v) => v["sensors.quantisation"] },
      { key: "sensors.daq_bits", label: "DAQ bits", min: 4, max: 16, step: 1, value: 12, unit: "bits",
        when: (v) => v["sensors.quantisation"] },
      { key: "sensors.computation_delay", label: "One sample of computation delay", type: "check", value: false },
    ],
  },
];

export const FIELDS = GROUPS.flatMap((g) => g.fields);

export function defaults(groups = GROUPS) {
  return Object.fromEntries(groups.flatMap((g) => g.fields).map((f) => [f.key, f.value]));
}

function put(target, path, value) {
  const parts = path.split(".");
  let node = target;
  for (const p of parts.slice(0, -1)) node = node[p] ??= {};
  node[parts[parts.length - 1]] = value;
}

/** The PATCH body for the named top-level sections: every field that applies, in SI units. */
export function toPatch(flat, sections, groups = GROUPS) {
  const body = {};
  for (const f of groups.flatMap((g) => g.fields)) {
    if (!sections.includes(f.key.split(".")[0])) continue;
    if (f.when && !f.when(flat)) continue;
    let value = flat[f.key];
    if (value === undefined) continue;
    if (f.scale) value *= f.scale;
    put(body, f.key, value);
    if (f.mirror) put(body, f.mirror, -value);
  }
  return body;
}

// A rig without a hand-made form gets one from its setup's JSON Schema
// (GET /api/v1/rigs): every leaf a field, its unit from the description.

const SUFFIX_UNITS = [["_rad_s", "rad/s"], ["_kg_m2", "kg·m²"], ["_nm", "N·m"], ["_rad", "rad"], ["_s", "s"],
  ["_v", "V"], ["_a", "A"], ["_n", "N"], ["_hz", "Hz"]];
const BIG = 1e5;

function unitOf(name, prop) {
  const m = /\(([^()]{1,24})\)\.?$/.exec(prop.description || "");
  if (m) return m[1];
  const hit = SUFFIX_UNITS.find(([suffix]) => name.endsWith(suffix));
  return hit ? hit[1] : "";
}

function resolve(schema, prop) {
  const ref = prop.$ref || (prop.allOf && prop.allOf[0] && prop.allOf[0].$ref);
  return ref ? schema.$defs[ref.split("/").pop()] : prop;
}

function leafFields(schema, node, prefix, defaults, out) {
  for (const [name, raw] of Object.entries(node.properties || {})) {
    const prop = resolve(schema, raw);
    const key = prefix ? `${prefix}.${name}` : name;
    const value = defaults?.[name];
    if (prop.type === "object" || prop.properties) {
      leafFields(schema, prop, key, value, out);
      continue;
    }
    const label = prop.title || name;
    if (prop.enum) {
      out.push({ key, label, type: "select", value: value ?? prop.default, options: prop.enum.map((e) => [e, e]) });
    } else if (prop.type === "boolean") {
      out.push({ key, label, type: "check", value: value ?? prop.default });
    } else if (prop.type === "number" || prop.type === "integer") {
      const d = Number(value ?? prop.default ?? 0);
      const min = prop.minimum ?? prop.exclusiveMinimum ?? -Infinity;
      const max = prop.maximum ?? prop.exclusiveMaximum ?? Infinity;
      const span = Math.max(Math.abs(d) * 4, 1);
      out.push({ key, label, value: d, unit: unitOf(name, prop), min, max,
        lo: min > -BIG ? min : Math.min(-span, d), hi: max < BIG ? max : Math.max(span, d),
        step: prop.type === "integer" ? 1 : "any" });
    }
  }
}

/** Form groups for any rig from its RigPublic (setup_schema + defaults). */
export function groupsFromSchema(rig) {
  const schema = rig.setup_schema;
  const groups = [];
  const loose = [];
  for (const [name, raw] of Object.entries(schema.properties || {})) {
    const prop = resolve(schema, raw);
    if (prop.type === "object" || prop.properties) {
      const fields = [];
      leafFields(schema, prop, name, rig.defaults?.[name], fields);
      groups.push({ title: name[0].toUpperCase() + name.slice(1), fields });
    } else {
      leafFields(schema, { properties: { [name]: raw } }, "", rig.defaults, loose);
    }
  }
  if (loose.length) groups.push({ title: "Sampling", fields: loose });
  return groups;
}
