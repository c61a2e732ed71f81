// Display units. The samples arrive in SI; the page converts only here.

/** 1 oz-in = 7.0616 mN·m (ounce-force inch). */
export const NM_PER_OZ_IN = 7.0616e-3;

/** The moment arm the load cell sits under (sim's LoadCellParams.arm_m). */
export const LOADCELL_ARM_M = 0.1;

/**
 * Load-cell force on the moment arm → the torque the rig's display shows, in oz-in.
 * This is the one place the page converts the load cell: F [N] · r [m] / (7.0616 mN·m per oz-in).
 */
export function loadcellTorqueOzIn(forceN, armM = LOADCELL_ARM_M) {
  return (forceN * armM) / NM_PER_OZ_IN;
}

/** The sentence the page shows under the plots so a student knows where oz-in comes from. */
export function loadcellNote(armM = LOADCELL_ARM_M) {
  return `Load cell shown as torque in oz-in: force × ${armM.toFixed(3)} m arm ÷ 7.0616 mN·m per oz-in ` +
    "(converted in one function, loadcellTorqueOzIn in static/js/units.js). Everything else is SI.";
}

export function fmt(value, digits = 3) {
  if (value === null || value === undefined || !Number.isFinite(value)) return "—";
  const a = Math.abs(value);
  if (a !== 0 && (a < 1e-3 || a >= 1e5)) return value.toExponential(2);
  return value.toFixed(digits);
}
