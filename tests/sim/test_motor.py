"""The motor: amplifier + armature + rotor must be the paper's 1.52/(1.01 s + 1).

The fuller model's R, L, k_t are free; J and b are derived so that the DC
gain is exactly K and one pole sits exactly at −1/τ. The amplifier (≈2.5 kHz)
and armature (≈1 kHz) poles add a delay of about a millisecond, which is the
only tolerance the comparisons below allow beyond rounding.
"""

from __future__ import annotations

import control as ct
import numpy as np
import pytest

from sim import FractionalRigParams, simulate
from sim.daq import DaqParams
from sim.motor import MotorParams, discretise
from sim.rigs.fractional.params import R_AD

PAPER = (1.52, 1.01)
OTHER = (2.0, 0.5)


def velocity_model(motor: MotorParams) -> ct.StateSpace:
    """Volts in, rad/s out; the angle state is dropped (it feeds nothing back)."""
    a, b = motor.state_space()
    return ct.ss(a[:3, :3], b[:3, :1], [[0.0, 0.0, 1.0]], [[0.0]])


def fast_lag_s(motor: MotorParams) -> float:
    """Sum of the time constants of the amplifier and armature poles."""
    fast = [p for p in motor.poles() if p < -10.0 / motor.time_constant_s]
    assert len(fast) == 2
    return float(sum(-1.0 / p for p in fast))


@pytest.mark.parametrize("gain,tau", [PAPER, OTHER], ids=["paper", "K2-tau0.5"])
def test_full_model_reduces_to_the_identified_first_order_plant(gain, tau):
    motor = MotorParams(gain_rad_s_per_v=gain, time_constant_s=tau)
    full = velocity_model(motor)
    assert ct.dcgain(full) == pytest.approx(gain, rel=1e-12)
    poles = np.sort(ct.poles(full).real)[::-1]
    assert poles[0] == pytest.approx(-1.0 / tau, rel=1e-12)
    # The other two are the amplifier and armature: far above the mechanics.
    assert np.all(poles[1:] < -100.0 / tau)
    assert np.all(np.abs(ct.poles(full).imag) == 0.0)

    t = np.linspace(0.0, 6.0 * tau, 6001)
    _, y_full = ct.step_response(full, t)
    _, y_paper = ct.step_response(ct.tf(gain, [tau, 1.0]), t)
    # A delay of the fast lag shifts the response by at most slope·lag = K·lag/τ.
    assert np.max(np.abs(y_full - y_paper)) <= 1.1 * gain * fast_lag_s(motor) / tau


def test_c2d_pole_is_the_engines_pole():
    pd = ct.c2d(ct.tf(1.52, [1.01, 1.0]), 1e-3, "zoh")
    pole = ct.poles(pd)[0].real
    assert pole == pytest.approx(0.99901, abs=5e-6)
    assert pole == pytest.approx(np.exp(-1e-3 / 1.01), rel=1e-12)
    # The transition matrix the engine is packed with has that pole too.
    ad = FractionalRigParams().pack()[R_AD:R_AD + 16].reshape(4, 4)
    eig = np.linalg.eigvals(ad).real
    assert np.min(np.abs(eig - pole)) < 1e-12
    assert np.max(eig) == pytest.approx(1.0)  # the angle integrator


def test_exact_zoh_discretisation_matches_control_c2d():
    motor = MotorParams()
    a, b = motor.state_space()
    ad, bd = discretise(a, b, 1e-3)
    ref = ct.c2d(ct.ss(a, b, np.eye(4), np.zeros((4, 2))), 1e-3, "zoh")
    np.testing.assert_allclose(ad, ref.A, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(bd, ref.B, rtol=1e-10, atol=1e-14)


@pytest.mark.parametrize("gain,tau", [PAPER, OTHER], ids=["paper", "K2-tau0.5"])
def test_open_loop_run_settles_at_k_times_v_with_time_constant_tau(quiet_rig, open_loop, gain, tau):
    volts = 3.0
    motor = MotorParams(gain_rad_s_per_v=gain, time_constant_s=tau)
    rig = quiet_rig(motor=motor)
    tr = simulate(open_loop(volts, rig), duration_s=12.0 * tau)
    dt = rig.sample_period_s
    t_end = tr["t"] + dt  # the state columns hold the state at the end of each period
    omega = tr["omega"]

    assert omega[-1] == pytest.approx(gain * volts, rel=2 * np.exp(-12.0))

    final = gain * volts
    t63 = float(np.interp(1.0 - np.exp(-1.0), omega / final, t_end))
    assert t63 == pytest.approx(tau, abs=dt + fast_lag_s(motor))

    # The log of the remaining error is a straight line of slope −1/τ.
    window = (t_end > 0.5 * tau) & (t_end < 4.0 * tau)
    slope = np.polyfit(t_end[window], np.log(1.0 - omega[window] / final), 1)[0]
    assert -1.0 / slope == pytest.approx(tau, rel=1e-4)


def test_dac_range_and_amplifier_limit_saturate_the_command(quiet_rig, open_loop):
    # 15 V asked: the ±10 V DAC clips first.
    tr = simulate(open_loop(15.0, quiet_rig()), duration_s=12.0)
    assert tr["control"].max() == 10.0
    assert tr["omega"][-1] == pytest.approx(1.52 * 10.0, rel=1e-4)
    # With a ±20 V converter the amplifier's own 12 V rail is the limit.
    tr = simulate(open_loop(15.0, quiet_rig(daq=DaqParams(enabled=False, dac_range_v=20.0))), duration_s=12.0)
    assert tr["control"].max() == 15.0
    assert tr["omega"][-1] == pytest.approx(1.52 * 12.0, rel=1e-4)


def test_a_plant_the_armature_cannot_realise_is_refused():
    # k/K < k² would need negative friction.
    with pytest.raises(ValueError, match="torque constant"):
        MotorParams(gain_rad_s_per_v=30.0)
    with pytest.raises(ValueError, match="motor.resistance_ohm"):
        MotorParams(resistance_ohm=0.0)
