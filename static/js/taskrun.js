// A task's visible run on the student's lab rig (GET /api/v1/labs/{lab}: each
// task's `bench`): the settings the grader's run sets, for the rig to run
// what the task grades (pid_tuning's speed step: a 2 rad/s step at 0.2 s,
// not the rig's default 10 rad/s at 0.5 s). The scenario is the reference
// and the load: what the run does not set of those goes back to its
// declared default, as in the grader's run. The student's own settings
// (the task's form) and what the lab locks are never touched.

const SCENARIO = ["reference.", "load."];

const same = (a, b) => (typeof a === "number" && typeof b === "number"
  ? Math.abs(a - b) <= 1e-9 * Math.max(Math.abs(a), Math.abs(b)) : JSON.stringify(a) === JSON.stringify(b));

/** The paths → values that put the rig at `task`'s run; null if it has none. `lab`: the lab (its locks). */
export function runTarget(task, rigInfo, lab) {
  if (!task.bench) return null;
  const locked = new Set([...Object.keys(lab.fixed ?? {}), ...(lab.randomised ?? [])]);
  const own = new Set(Object.keys(task.submission_schema?.properties?.setup?.["x-settings"] ?? {}));
  const target = {};
  for (const s of rigInfo?.settings ?? []) {
    if (locked.has(s.path) || own.has(s.path) || !SCENARIO.some((p) => s.path.startsWith(p))) continue;
    target[s.path] = s.default;
  }
  for (const [path, value] of Object.entries(task.bench.setup)) if (!locked.has(path)) target[path] = value;
  return target;
}

/** The settings of `target` the rig (`values`, by path) runs otherwise: [{path, label, rig, run}]. */
export function runDiff(target, values, rigInfo) {
  const decl = Object.fromEntries((rigInfo?.settings ?? []).map((s) => [s.path, s]));
  return Object.entries(target ?? {}).filter(([path, v]) => !same(values?.[path], v))
    .map(([path, v]) => ({ path, label: labelOf(path, decl[path]), unit: decl[path]?.unit ?? "", rig: values?.[path], run: v }));
}

/** "reference amplitude", "load amplitude": the reference's and the load's settings share their labels. */
function labelOf(path, setting) {
  const label = setting?.label ?? path;
  const top = SCENARIO.find((p) => path.startsWith(p));
  return top ? `${top.slice(0, -1)} ${label.toLowerCase()}` : label;
}

/** "reference amplitude 10 → 2 rad/s": one difference between the rig and the run. */
export function diffText(d) {
  const show = (v) => (typeof v === "number" ? String(+v.toPrecision(6)) : v === null || v === undefined ? "—"
    : Array.isArray(v) ? `${v.length} points` : String(v));
  return `${d.label} ${show(d.rig)} → ${show(d.run)}${typeof d.run === "number" && d.unit ? ` ${d.unit}` : ""}`;
}

/** "the 2 rad/s step, 4 s from rest": the run as the task's line names it. */
export function runName(task) {
  return `${task.bench.scenario}, ${+task.bench.duration_s.toPrecision(6)} s from rest`;
}
