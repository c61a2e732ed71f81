"""Dead weights on the calibration arm: the load cell against known torques.

A mass ``m`` hung ``L`` from the shaft's axis loads the housing with
``m g L``; once the housing settles the spring holds it, ``k r² φ = m g L``,
so the cell's bridge sees ``F = m g L / r`` and the conditioner reports
``(1 + gain_error) (F + noise) + offset_v / gain`` newtons on the nominal
scale. Each hang is a step: the housing settles in a few ``1/(ζ ω_n)``
(3 ms at the defaults); a weight stays 1 s, a thousand readings.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from sim import FractionalBatch, FractionalRigParams, simulate
from sim.errors import SettingError
from sim.loadcell import STANDARD_GRAVITY_M_S2, CalibrationArm, LoadCellParams
from sim.rigs.fractional.settings import SETTINGS, session_config

ARM_M = 0.15
HOLD_S = 1.0
SETTLED_S = 0.05


def hang(config, masses_kg, seed: int = 0) -> list[np.ndarray]:
    """The settled load-cell readings (N) with each mass hung in turn, live, as the bench does it."""
    batch = FractionalBatch([config], np.random.default_rng(seed))
    dt = config.rig.sample_period_s
    readings = []
    for m in masses_kg:
        rig = replace(config.rig, calibration=CalibrationArm(arm_m=ARM_M, mass_kg=m))
        batch.configure(0, replace(config, rig=rig))
        tr = batch.run(HOLD_S)[0]
        readings.append(tr["loadcell_force"][int(SETTLED_S / dt):])
    return readings


@pytest.mark.parametrize("mass_kg", [0.2, 1.0, 2.5])
def test_a_hung_mass_reads_m_g_l_through_the_cells_own_gain_and_offset(open_loop, mass_kg):
    # The rig as it ships: noise, 12-bit ADC, plus a miscalibrated cell; motor off, no brake load.
    cell = LoadCellParams(gain_error=0.03, offset_v=0.05)
    config = open_loop(0.0, FractionalRigParams(loadcell=cell))
    (force,) = hang(config, [mass_kg])
    true_n = mass_kg * STANDARD_GRAVITY_M_S2 * ARM_M / cell.arm_m
    expected = (1 + cell.gain_error) * true_n + cell.offset_v / cell.conditioner_v_per_n
    # Within the mean's noise: σ (1 + gain error) / √n, five of them. The noise, about one ADC
    # code, dithers the quantisation, whose bias is then far below that.
    sigma_mean = cell.noise_n * (1 + cell.gain_error) / np.sqrt(force.size)
    assert np.mean(force) == pytest.approx(expected, abs=5 * sigma_mean)
    # The spread: the noise and a uniform quantisation error of one code (12 bits over ±5 V at 0.1 V/N).
    lsb_n = 2 * 5.0 / 4096 / cell.conditioner_v_per_n
    spread = np.hypot(cell.noise_n * (1 + cell.gain_error), lsb_n / np.sqrt(12))
    assert np.std(force) == pytest.approx(spread, rel=0.1)


def test_an_ideal_cell_reads_exactly_m_g_l_over_its_arm_and_the_column_carries_m_g_l(quiet_rig, open_loop):
    rig = replace(quiet_rig(), calibration=CalibrationArm(arm_m=ARM_M, mass_kg=1.0))
    tr = simulate(open_loop(0.0, rig), duration_s=HOLD_S)
    torque = 1.0 * STANDARD_GRAVITY_M_S2 * ARM_M
    assert tr["loadcell_force"][-1] == pytest.approx(torque / rig.loadcell.arm_m, rel=1e-9)
    np.testing.assert_array_equal(tr["calibration_torque"], torque)
    assert tr.units["calibration_torque"] == "N·m"


def test_the_weights_load_the_housing_not_the_shaft(quiet_rig, open_loop):
    # The motor turning against the brake: the hung mass changes the cell's reading, never the shaft's motion.
    runs = [simulate(open_loop(6.0, replace(quiet_rig(), calibration=CalibrationArm(mass_kg=m)), load=2.0),
                     duration_s=0.5) for m in (0.0, 2.0)]
    np.testing.assert_array_equal(runs[0]["omega"], runs[1]["omega"])
    shift = runs[1]["loadcell_force"][-1] - runs[0]["loadcell_force"][-1]
    assert shift == pytest.approx(2.0 * STANDARD_GRAVITY_M_S2 * CalibrationArm().arm_m / 0.1, rel=1e-9)


def test_loading_up_then_down_shows_the_cells_declared_hysteresis(quiet_rig, open_loop):
    # A critically damped housing does not overshoot, so each hang approaches its force from one side
    # (at ζ = 0.5 a sudden hang overshoots by 16 % of the step, more than the band).
    cell = LoadCellParams(noise_n=0.0, hysteresis=0.01, damping_ratio_with_damper=1.0)
    width_n = cell.hysteresis * cell.full_scale_n
    up, down = (0.0, 0.5, 1.0, 2.0, 3.0), (2.0, 1.0, 0.5, 0.0)
    readings = [r[-1] for r in hang(open_loop(0.0, quiet_rig(loadcell=cell)), up + down)]
    true = {m: m * STANDARD_GRAVITY_M_S2 * ARM_M / cell.arm_m for m in up}
    rising, falling = dict(zip(up, readings[:len(up)], strict=True)), dict(zip(down, readings[len(up):], strict=True))
    for m in (0.5, 1.0, 2.0, 3.0):
        assert rising[m] == pytest.approx(true[m] - width_n / 2, abs=1e-9)
    for m in (2.0, 1.0, 0.5):
        assert falling[m] - rising[m] == pytest.approx(width_n, abs=1e-9)
    # Unloaded, the cell keeps half its band: the residual a calibration sees at zero.
    assert falling[0.0] == pytest.approx(width_n / 2, abs=1e-9)


def test_the_settings_build_the_arm_and_change_the_run(open_loop):
    values = SETTINGS.validate({"rig": {"calibration": {"arm_m": 0.2, "mass_kg": 0.5}}})
    config = session_config(values)
    assert config.rig.calibration == CalibrationArm(arm_m=0.2, mass_kg=0.5)
    assert SETTINGS.defaults()["rig.calibration.mass_kg"] == 0.0
    loaded = simulate(config, duration_s=HOLD_S)
    bare = simulate(session_config(SETTINGS.defaults()), duration_s=HOLD_S)
    lift = np.mean(loaded["loadcell_force"][50:]) - np.mean(bare["loadcell_force"][50:])
    assert lift == pytest.approx(0.5 * STANDARD_GRAVITY_M_S2 * 0.2 / 0.1, abs=0.01)


@pytest.mark.parametrize(("changes", "path"), [
    ({"mass_kg": -0.1}, "rig.calibration.mass_kg"),
    ({"mass_kg": 10.5}, "rig.calibration.mass_kg"),
    ({"arm_m": 0.0}, "rig.calibration.arm_m"),
    ({"arm_m": 1.5}, "rig.calibration.arm_m"),
])
def test_bad_calibration_settings_name_the_field(changes, path):
    with pytest.raises(SettingError) as err:
        SETTINGS.validate({"rig": {"calibration": changes}})
    assert err.value.path == path


def test_the_arm_itself_refuses_a_negative_mass():
    with pytest.raises(SettingError) as err:
        CalibrationArm(mass_kg=-1.0)
    assert err.value.path == "calibration.mass_kg"
