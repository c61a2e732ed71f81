"""The rig stepped one period at a time with the built-in law outside the kernel
(sim.rigs.fractional.stepwise + sim.controllers.law) is the fused kernel, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from sim.controllers.law import LawRunner
from sim.rigs import RIGS
from sim.rigs.fractional.batch import COLUMNS, FractionalBatch
from sim.rigs.fractional.stepwise import SENSE_COLUMNS, FractionalStepper

KIND = RIGS["fractional"]

#: Each law at its defaults and at one other setting (a different loop, sensor, delay, load or reference).
SETUPS = {
    "open_loop": ({"controller": {"kind": "open_loop"}, "reference": {"kind": "step", "amplitude": 6.0}},
                  {"controller": {"kind": "open_loop"},
                   "rig": {"computation_delay": True, "brake": {"mode": "physical"}},
                   "load": {"profile": {"kind": "constant", "offset": 1.0}}}),
    "pid": ({"controller": {"kind": "pid"}},
            {"controller": {"kind": "pid", "loop": "position", "pid": {"kp": 5.0, "ki": 0.0, "kd": 0.5}},
             "rig": {"velocity_source": "encoder"}, "reference": {"kind": "square"}}),
    "afc": ({"controller": {"kind": "afc"}},
            {"controller": {"kind": "afc", "afc": {"gain": 25.0}},
             "load": {"profile": {"kind": "sine", "amplitude": 2.0}}}),
    "rc": ({"controller": {"kind": "rc", "rc": {"period_s": 0.5}}},
           {"controller": {"kind": "rc", "loop": "position", "rc": {"period_s": 0.25, "cutoff_rad_s": 16.0}},
            "reference": {"kind": "sine", "amplitude": 1.0}}),
    "acfc": ({"controller": {"kind": "acfc"}},
             {"controller": {"kind": "acfc", "loop": "position", "acfc": {"k": 5.0}},
              "rig": {"computation_delay": True}, "reference": {"kind": "square"}}),
    "spalc": ({"controller": {"kind": "spalc"}},
              {"controller": {"kind": "spalc", "spalc": {"gain": 1.0}}, "rig": {"velocity_source": "encoder"},
               "reference": {"kind": "sine", "amplitude": 3.0}}),
    "smc": ({"controller": {"kind": "smc"}},
            {"controller": {"kind": "smc", "smc": {"law": "boundary_layer"}},
             "rig": {"velocity_source": "encoder", "computation_delay": True}}),
}
N_STEPS = 1500


def _config(setup):
    return KIND.config(KIND.validate(setup))


def stepped(config, seed: int, n_steps: int) -> np.ndarray:
    """The trace of an external loop: sense, the built-in law, actuate, observe the applied volts."""
    stepper = FractionalStepper([config], np.random.default_rng(seed))
    law = LawRunner(config.controller, config.reference, config.rig.sample_period_s)
    t_col, theta_col, omega_col = (SENSE_COLUMNS.index(c) for c in ("t", "theta_m", "omega_m"))
    rows = np.empty((n_steps, len(COLUMNS)))
    for k in range(n_steps):
        sensed = stepper.sense()[0]
        u = law(sensed[t_col], sensed[theta_col], sensed[omega_col])
        row = stepper.actuate(np.array([u]))[0]
        law.observe(sensed[omega_col], row[COLUMNS.index("control")])
        law.fill_internal(row)
        rows[k] = row
    return rows


@pytest.mark.parametrize("setting", ["defaults", "other"])
@pytest.mark.parametrize("law", list(SETUPS))
def test_stepper_plus_law_is_the_fused_kernel_bit_for_bit(law, setting):
    config = _config(SETUPS[law][0 if setting == "defaults" else 1])
    assert config.controller.kind == law
    fused = FractionalBatch([config], np.random.default_rng(11)).advance(N_STEPS)[0]
    outside = stepped(config, 11, N_STEPS)
    assert np.isfinite(fused).all()
    # Not approximately: the same operations in the same order on the same noise.
    np.testing.assert_array_equal(outside, fused)
    assert np.ptp(fused[:, COLUMNS.index("control")]) > 0.0  # the loop did something


def test_sense_is_idempotent_until_actuate_and_reports_the_instruments():
    config = _config({"controller": {"kind": "open_loop"}, "reference": {"kind": "constant", "offset": 5.0}})
    stepper = FractionalStepper([config, config], np.random.default_rng(2))
    for _ in range(400):
        first = stepper.sense()
        assert np.array_equal(first, stepper.sense())
        row = stepper.actuate(np.array([5.0, 0.0]))
    theta = first[:, SENSE_COLUMNS.index("theta_m")]
    resolution = config.rig.encoder.resolution_rad
    assert np.allclose(theta / resolution, np.round(theta / resolution))  # whole encoder counts
    # Row 0 spins up toward K·u = 1.52·5 V; row 1 (0 V) stays at rest.
    assert 0.2 * 7.6 < row[0, COLUMNS.index("omega")] < 7.6 and row[1, COLUMNS.index("omega")] == 0.0


def test_a_non_finite_command_faults_only_its_row():
    config = _config({})
    stepper = FractionalStepper([config, config], np.random.default_rng(4))
    stepper.actuate(np.array([1.0, 1.0]))
    row = stepper.actuate(np.array([np.nan, 1.0]))
    assert np.isnan(row[0]).all() and np.isfinite(row[1]).all()
    assert stepper.faulted().tolist() == [True, False]
    assert np.isnan(stepper.sense()[0]).all()
    stepper.reset(0)
    assert stepper.faulted().tolist() == [False, False]


def test_a_commanded_coil_voltage_brakes_the_shaft_through_the_physical_brake():
    config = _config({"controller": {"kind": "open_loop"}})
    free = FractionalStepper([config], np.random.default_rng(1))
    braked = FractionalStepper([config], np.random.default_rng(1))
    for _ in range(1500):
        a = free.actuate(np.array([6.0]))
        b = braked.actuate(np.array([6.0]), coil_v=np.array([6.0]))
    omega, current = COLUMNS.index("omega"), COLUMNS.index("coil_current")
    brake = config.rig.brake
    assert b[0, current] == pytest.approx(6.0 / brake.coil_resistance_ohm, rel=1e-3)  # settled through the coil lag
    assert b[0, omega] < 0.8 * a[0, omega]
