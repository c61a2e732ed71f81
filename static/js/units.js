// Display units. The samples arrive in SI; the page converts only here.

/** The unit the rig's display shows the load cell in (the one signal the page does not show in SI). */
export const OZ_IN = "oz-in";

/** 1 oz-in = 7.0616 mN·m (ounce-force inch). */
export const NM_PER_OZ_IN = 7.0616e-3;

/**
 * Load-cell force on the moment arm → the torque the rig's display shows, in oz-in.
 * This is the one place the page converts the load cell: F [N] · r [m] / (7.0616 mN·m per oz-in).
 * `armM` is the session's rig.loadcell.arm_m.
 */
export function loadcellTorqueOzIn(forceN, armM) {
  return (forceN * armM) / NM_PER_OZ_IN;
}

/** The sentence under the plots: where the oz-in figure comes from, in a student's words. */
export function loadcellNote(armM) {
  return `The load cell measures the force on the brake's ${+(armM * 100).toPrecision(4)} cm arm; the chart shows the torque that ` +
    "force makes (force × arm), in ounce-inches as the rig's display does: 1 oz-in = 7.06 mN·m, so 1 N on " +
    `the arm is ${fmt(loadcellTorqueOzIn(1, armM), 1)} oz-in. Every other signal is in SI units.`;
}

export function fmt(value, digits = 3) {
  if (value === null || value === undefined || !Number.isFinite(value)) return "—";
  const a = Math.abs(value);
  if (a !== 0 && (a < 1e-3 || a >= 1e5)) return value.toExponential(2);
  return value.toFixed(digits);
}
