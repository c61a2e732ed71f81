"""The brake housing on its load cell: a mass on a spring that rings after a step.

``J φ'' + c φ' + k r² φ = T`` and ``F = k r φ``: after a load step the force
rings at the damped natural frequency ``f_n √(1 − ζ²)`` with an envelope
``e^(−ζ ω_n t)`` and settles at ``T / r``. Sampled at 10 kHz so a 100 Hz ring
has a hundred samples a period.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim import Waveform, simulate
from sim.loadcell import LoadCellParams
from sim.motor import MotorParams

DT = 1e-4
T_STEP = 0.01
LOAD_V = 4.0
TORQUE_NM = LOAD_V * MotorParams().volt_to_nm


def ring(quiet_rig, open_loop, cell: LoadCellParams, duration_s: float = 0.4):
    # The emulated brake applies exactly the asked torque, so the housing sees a clean step.
    rig = quiet_rig(loadcell=cell, sample_period_s=DT)
    tr = simulate(open_loop(0.0, rig, load=Waveform.step(LOAD_V, at_s=T_STEP)), duration_s=duration_s)
    after = tr["t"] >= T_STEP
    return tr["t"][after] - T_STEP, tr["loadcell_force"][after]


def crossing_times(t: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Linear-interpolated times where x changes sign."""
    i = np.nonzero(np.signbit(x[1:]) != np.signbit(x[:-1]))[0]
    return t[i] - x[i] * (t[i + 1] - t[i]) / (x[i + 1] - x[i])


@pytest.mark.parametrize("fn_hz", [100.0, 200.0])
def test_undamped_cell_rings_at_its_natural_frequency(quiet_rig, open_loop, fn_hz):
    cell = LoadCellParams(natural_frequency_hz=fn_hz, damper=False, noise_n=0.0)
    t, force = ring(quiet_rig, open_loop, cell)
    static = TORQUE_NM / cell.arm_m
    crossings = crossing_times(t, force - static)[:20]  # ten periods
    period = 2.0 * float(np.mean(np.diff(crossings)))
    zeta = cell.damping_ratio_without_damper
    expected = fn_hz * math.sqrt(1.0 - zeta**2)
    # Interpolated crossings are good to a fifth of a sample, spread over ten periods.
    period_error_s = 0.2 * DT / 10
    assert 1.0 / period == pytest.approx(expected, abs=expected**2 * period_error_s)


def test_ring_decays_with_the_damping_ratio(quiet_rig, open_loop):
    fn = 100.0
    wn = 2 * math.pi * fn
    for damper, zeta in ((False, 0.05), (True, 0.5)):
        cell = LoadCellParams(natural_frequency_hz=fn, damper=damper, noise_n=0.0)
        assert cell.damping_ratio == zeta
        t, force = ring(quiet_rig, open_loop, cell)
        dev = np.abs(force / (TORQUE_NM / cell.arm_m) - 1.0)
        # The envelope of a second-order step is e^(−ζωₙt)/√(1 − ζ²).
        for t0 in (0.005, 0.02, 0.04):
            later = t >= t0
            envelope = math.exp(-zeta * wn * t0) / math.sqrt(1.0 - zeta**2)
            assert dev[later].max() <= envelope * 1.02
        if not damper:
            # Still ringing at a third of its first swing after 20 ms …
            assert dev[(t >= 0.02) & (t < 0.03)].max() > 0.3
            # … and the log decrement over ten periods gives ζ back.
            peaks = [dev[(t >= k / fn) & (t < (k + 1) / fn)].max() for k in (1, 11)]
            assert math.log(peaks[0] / peaks[1]) / (10 * 2 * math.pi) == pytest.approx(zeta, rel=0.05)
        else:
            # With the damper it is down to a few thousandths in two periods.
            assert dev[t >= 0.02].max() < 3e-3


@pytest.mark.parametrize("arm_m", [0.1, 0.05])
def test_static_force_is_torque_over_arm(quiet_rig, open_loop, arm_m):
    cell = LoadCellParams(arm_m=arm_m, noise_n=0.0)
    _, force = ring(quiet_rig, open_loop, cell, duration_s=0.2)
    assert force[-1] == pytest.approx(TORQUE_NM / arm_m, rel=1e-9)


def test_loadcell_reading_is_quantised_on_its_own_range(open_loop):
    # Defaults: converters on, ±5 V over a 0.1 V/N conditioner: 12-bit steps of 10/4096/0.1 N.
    from sim import FractionalRigParams
    tr = simulate(open_loop(0.0, FractionalRigParams(), load=LOAD_V), duration_s=0.2)
    lsb_n = 2 * 5.0 / 4096 / 0.1
    codes = tr["loadcell_force"] / lsb_n
    np.testing.assert_allclose(codes, np.round(codes), atol=1e-9)
    # The noise (σ 0.02 N, about one code) does not bias the static reading.
    assert np.mean(tr["loadcell_force"][100:]) == pytest.approx(TORQUE_NM / 0.1, abs=0.01)


def test_bad_loadcell_parameters_name_the_field():
    with pytest.raises(ValueError, match="natural_frequency_hz"):
        LoadCellParams(natural_frequency_hz=0.0)
    with pytest.raises(ValueError, match="noise_n"):
        LoadCellParams(noise_n=-1.0)
