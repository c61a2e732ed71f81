// Display units. The samples arrive in SI; the page converts only here.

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

/** The sentence under the plots, so a student knows where oz-in comes from. */
export function loadcellNote(armM) {
  return `The load cell is shown as a torque in ounce-inches (oz-in), as the rig's display shows it: the ` +
    `force on the cell times the ${armM.toFixed(3)} m moment arm, divided by 7.0616 mN·m (one oz-in). ` +
    "Everything else is in SI units.";
}

export function fmt(value, digits = 3) {
  if (value === null || value === undefined || !Number.isFinite(value)) return "—";
  const a = Math.abs(value);
  if (a !== 0 && (a < 1e-3 || a >= 1e5)) return value.toExponential(2);
  return value.toFixed(digits);
}
