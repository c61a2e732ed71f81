// What each rig's page says and how its form is laid out. Presentation only:
// every default, range, unit and label comes from the server (GET /api/v1/rigs).

import { fmt, loadcellNote, loadcellTorqueOzIn, OZ_IN } from "./units.js";

const last = (data, name) => (data[name] && data[name].length ? data[name][data[name].length - 1] : undefined);
/** A column's newest value with its unit as GET /rigs serves it (`units`: RigPublic.column_units). */
const newest = (data, units, name, digits) => `${fmt(last(data, name), digits)} ${units[name] ?? ""}`.trim();

export const OVERLAYS = {
  fractional: {
    groups: [
      { title: "Controller", paths: ["controller"] },
      { title: "Reference", paths: ["reference"] },
      { title: "Brake and load", paths: ["rig.brake.mode", "load"] },
      { title: "Calibration weights", paths: ["rig.calibration"], open: false },
      { title: "Sampling and sensors", paths: ["rig.sample_period_s", "rig.computation_delay", "rig.velocity_source",
        "rig.velocity_window", "rig.encoder", "rig.daq", "rig.tach"] },
      { title: "Motor", paths: ["rig.motor"], open: false },
      { title: "Brake", paths: ["rig.brake"], open: false },
      { title: "Load cell", paths: ["rig.loadcell"], open: false },
    ],
    display: { "rig.sample_period_s": { unit: "ms", scale: 1e-3 } },
    notes: {
      // Issue 17: the physical brake rises from zero (a Prandtl–Ishlinskii hysteresis, not a dead band).
      "rig.brake.mode": "The physical brake only resists motion, lags its coil, and after a large load keeps a " +
        "little torque (up to 2.5 % of rated: its hysteresis); a load that swings to and fro ever smaller clears it.",
      "rig.calibration.mass_kg": "Hang it with the shaft still (motor off, or the brake holding it): the load " +
        "cell then reads m·g·L on top of any brake torque.",
    },
    readout: (data, setup, units) => {
      const force = last(data, "loadcell_force");
      const arm = setup["rig.loadcell.arm_m"];
      return `t = ${newest(data, units, "t", 2)} · ω = ${newest(data, units, "velocity", 2)} · ` +
        `u = ${newest(data, units, "control", 2)} · load cell ` +
        `${fmt(force === undefined ? undefined : loadcellTorqueOzIn(force, arm), 2)} ${OZ_IN}`;
    },
    unitNote: (setup) => loadcellNote(setup["rig.loadcell.arm_m"]),
    viewHint: "Shaft and encoder disc turn with the measured angle; the brake housing glows with coil current; " +
      "the moment arm's deflection is drawn ×50; a hung calibration weight hangs at its arm's end.",
  },
  dynamic: {
    groups: [
      { title: "Drive torque demand", paths: ["reference"] },
      { title: "Emulated load", paths: ["load"] },
      { title: "LV controller (load machine)", paths: ["controller"] },
      { title: "Sampling and sensors", paths: ["rig.sample_period_s", "rig.speed_source", "rig.encoder_counts_per_rev",
        "rig.observer_bandwidth_rad_s", "rig.transducer"] },
      { title: "Drive machine", paths: ["rig.drive"], open: false },
      { title: "Load machine", paths: ["rig.load"], open: false },
    ],
    display: { "rig.sample_period_s": { unit: "ms", scale: 1e-3 } },
    notes: {
      "load.kind": "The load machine, under LV control, makes the drive feel this mechanical system.",
    },
    readout: (data, _setup, units) => `t = ${newest(data, units, "t", 2)} · ` +
      `ω = ${newest(data, units, "velocity", 2)} · drive ${newest(data, units, "drive_torque", 1)} · ` +
      `transducer ${newest(data, units, "transducer_torque", 1)}`,
    unitNote: () => "Torques in N·m, currents in A, speed in rad/s: everything is SI. The backlash chart is the " +
      "drive's angle ahead of the load's (rad): inside ± the half-gap the shaft is slack and passes no torque.",
    viewHint: "The drive and load machines turn with the measured angle; the load machine glows with its " +
      "current; the emulated flywheel and the backlash jaw show the load the drive feels.",
  },
};
