"""The controllers on the velocity loop: the filtered PID, anti-windup, limits, AFC."""

from __future__ import annotations

import dataclasses
import math

import control as ct
import numpy as np
import pytest

from sim import (
    AFCParams,
    ControllerSpec,
    FractionalBatch,
    FractionalRigParams,
    LoadSpec,
    PIDParams,
    SessionConfig,
    SMCParams,
    Waveform,
    simulate,
)
from sim.controllers.pid import PID_STATE, pid_step
from sim.controllers.row import PARAMETERS, STARTED, STATE
from sim.controllers.smc import SMC_STATE, smc_step
from sim.metrics import step_info
from sim.motor import MotorParams

DT = 1e-3


def pid_session(rig, setpoint, pid=PIDParams(), kind="pid", **controller):
    reference = setpoint if isinstance(setpoint, Waveform) else Waveform.constant(setpoint)
    return SessionConfig(rig=rig, controller=ControllerSpec(kind=kind, pid=pid, **controller), reference=reference)


# --- PID ------------------------------------------------------------------------

def test_filtered_derivative_kd4_is_stable_at_1khz_on_the_real_sensors(discrete_pid_loop):
    # Tach, 12-bit converters and noise on: the paper's loop still settles at 6 rad/s.
    tr = simulate(pid_session(FractionalRigParams(), 6.0), duration_s=15.0)
    info = step_info(tr["t"], tr["omega"], 6.0, tail_s=2.0)
    assert info.steady_state_error == pytest.approx(0.0, abs=0.01)
    assert info.settling_time_s < 6.0
    assert np.max(np.abs(ct.poles(discrete_pid_loop(DT, PIDParams())))) < 1.0


def test_a_raw_difference_derivative_is_not(quiet_rig, discrete_pid_loop):
    # N → ∞ turns Kd·N(1 − z⁻¹)/(1 + N·dt) into the raw difference Kd(1 − z⁻¹)/dt.
    raw = PIDParams(derivative_filter_rad_s=1e7)
    poles = ct.poles(discrete_pid_loop(DT, raw))
    # Kd·K(1 − e^(−dt/τ))/dt ≈ 6: the derivative alone has a loop gain of six per sample.
    assert np.max(np.abs(poles)) > 1.2
    tail = simulate(pid_session(quiet_rig(), 6.0, raw), duration_s=3.0).window(2.0, 3.0)
    # The rails hold it to a limit cycle that never settles.
    assert np.ptp(tail["control"]) > 15.0
    assert np.ptp(tail["omega"]) > 0.01
    filtered = simulate(pid_session(quiet_rig(), 6.0), duration_s=3.0).window(2.0, 3.0)
    assert np.ptp(filtered["control"]) < 0.1


def test_integrator_is_frozen_while_the_output_is_saturated(quiet_rig):
    # 20 rad/s is out of reach (10 V × 1.52 = 15.2 rad/s): the PID sits on its limit.
    batch = FractionalBatch([pid_session(quiet_rig(), 20.0)], np.random.default_rng(0))
    integral = []
    for _ in range(30):
        tr = batch.run(0.1)[0]
        assert np.all(tr["control"] == 10.0)
        integral.append(batch.ctrl_state[0, PID_STATE.integral])
    assert np.all(np.array(integral) == 0.0)


def test_anti_windup_only_lets_the_integrator_unwind():
    c = ControllerSpec(pid=PIDParams(kp=12.0, ki=4.0, kd=0.0)).pack(DT)
    s = STATE.zeros()
    s[STARTED] = 1.0
    s[PID_STATE.integral] = 11.0  # already past the 10 V limit
    assert pid_step(c, s, 0.5, 0.0, 0.0, DT) == 10.0
    assert s[PID_STATE.integral] == 11.0  # pushing further up: held
    assert pid_step(c, s, -0.05, 0.0, 0.0, DT) == 10.0  # 11 − 0.6 still over the limit
    assert s[PID_STATE.integral] == pytest.approx(11.0 - 4.0 * 0.05 * DT)  # pulling back down: allowed
    s[PID_STATE.integral] = -11.0
    assert pid_step(c, s, -0.5, 0.0, 0.0, DT) == -10.0
    assert s[PID_STATE.integral] == -11.0


def test_anti_windup_prevents_the_overshoot_of_a_wound_up_integrator(quiet_rig):
    # 14 rad/s needs 9.2 V: reachable, but the approach is saturated for a second.
    # The wound-up comparison leaves the PID unlimited and only the DAC clips.
    guarded = simulate(pid_session(quiet_rig(), 14.0), duration_s=15.0)
    wound = simulate(pid_session(quiet_rig(), 14.0, PIDParams(u_min_v=-1e3, u_max_v=1e3)), duration_s=15.0)
    assert np.max(guarded["control"]) == np.max(wound["control"]) == 10.0
    g = step_info(guarded["t"], guarded["omega"], 14.0)
    w = step_info(wound["t"], wound["omega"], 14.0)
    assert g.overshoot_pct < 0.5
    assert w.overshoot_pct > 5.0
    assert g.settling_time_s < 0.5 * w.settling_time_s


def test_output_limits_are_respected(quiet_rig):
    pid = PIDParams(u_min_v=-2.0, u_max_v=5.0)
    tr = simulate(pid_session(quiet_rig(), Waveform.square(-10.0, 10.0, period_s=2.0), pid), duration_s=4.0)
    assert tr["control"].min() == -2.0
    assert tr["control"].max() == 5.0


def test_derivative_on_error_kicks_at_a_setpoint_step(quiet_rig):
    step = Waveform.step(0.1, at_s=0.5)
    on_y = simulate(pid_session(quiet_rig(), step), duration_s=0.6)
    on_e = simulate(pid_session(quiet_rig(), step, PIDParams(derivative_on="error")), duration_s=0.6)
    k = int(np.argmax(on_y["reference"] > 0))
    assert on_y["control"][k] == pytest.approx(12.0 * 0.1, rel=1e-9)  # just Kp·Δr
    # On the error the filtered derivative adds Kd·N/(1 + N·dt) per unit step at once.
    assert on_e["control"][k] == pytest.approx((12.0 + 4.0 * 20.0 / (1 + 20.0 * DT)) * 0.1, rel=1e-9)
    with pytest.raises(ValueError, match="derivative_on"):
        PIDParams(derivative_on="setpoint")


# --- AFC ------------------------------------------------------------------------

@pytest.mark.parametrize("omega,amplitude,phase", [(2.0, 2.0, 0.0), (3.0, 1.5, 0.7)], ids=["paper", "omega3"])
def test_afc_parameters_converge_to_the_loads_fourier_coefficients(quiet_rig, omega, amplitude, phase):
    load = LoadSpec(profile=Waveform.sine(amplitude, omega, offset=2.5, phase_rad=phase))
    config = SessionConfig(rig=quiet_rig(), controller=ControllerSpec(kind="afc", afc=AFCParams(omega, 10.0)),
                           reference=Waveform.constant(6.0), load=load)
    tr = simulate(config, duration_s=60.0)
    theta = np.array([tr["afc.theta1"][-1], tr["afc.theta2"][-1]])
    # d = A sin(ωt + φ) = A sin φ · cos ωt + A cos φ · sin ωt.
    expected = amplitude * np.array([math.sin(phase), math.cos(phase)])
    # The feedforward reaches the rotor through the amplifier and armature, about
    # a millisecond (λ) late, so θ settles that much ahead in phase: A·ω·λ off.
    motor = MotorParams()
    lag = sum(-1.0 / p for p in motor.poles() if p < -100.0)
    assert np.hypot(*(theta - expected)) <= amplitude * omega * lag * 1.1 + 1e-3
    ahead = amplitude * np.array([math.sin(phase + omega * lag), math.cos(phase + omega * lag)])
    np.testing.assert_allclose(theta, ahead, atol=1e-3)
    # And the ripple it cancels is gone from the error.
    last = tr.window(50.0, 60.0)
    assert np.std(last["error"]) < 1e-3


def test_afc_adapts_along_the_regressor_with_y_equal_to_omega_minus_r():
    # θ' = −g·y·φ with y = ω − r (the other sign diverges); the kernel passes −e.
    # One step with the shaft slow (y < 0) must raise θ along φ.
    from sim.controllers.afc import AFC_STATE, afc_step
    c = ControllerSpec(kind="afc", afc=AFCParams(2.0, 10.0)).pack(DT)
    s = STATE.zeros()
    t = 0.3
    afc_step(c, s, -1.0, t, DT)  # y = −1: the shaft is slow
    np.testing.assert_allclose(s[[AFC_STATE.theta1, AFC_STATE.theta2]],
                               10.0 * DT * np.array([math.cos(2 * t), math.sin(2 * t)]))


# --- SMC laws -------------------------------------------------------------------

@pytest.mark.parametrize("law,x1,x2,expected", [
    ("switching", 0.3, -0.1, -4.0),
    ("switching", -0.3, 0.1, 4.0),
    ("reduced", 0.3, -0.1, -0.1 * -0.1 + 2.0 * math.cos(0.3) - 2.0),
    ("boundary_layer", 0.1, 0.05, -0.1 * 0.05 + 2.0 * math.cos(0.1) - 2.0 * 0.15 / 0.5),
])
def test_smc_laws(law, x1, x2, expected):
    c = ControllerSpec(kind="smc", loop="position", smc=SMCParams(law=law)).pack(DT)
    s = STATE.zeros()
    assert smc_step(c, s, x1, x2) == pytest.approx(expected, rel=1e-12)
    assert s[SMC_STATE.surface] == pytest.approx(x1 + x2)


def test_bad_controller_parameters_name_the_field():
    with pytest.raises(ValueError, match="derivative_filter_rad_s"):
        PIDParams(derivative_filter_rad_s=0.0)
    with pytest.raises(ValueError, match="u_min_v"):
        PIDParams(u_min_v=5.0, u_max_v=5.0)
    with pytest.raises(ValueError, match="controller.kind"):
        ControllerSpec(kind="lqr")
    with pytest.raises(ValueError, match="smc.law"):
        SMCParams(law="super-twisting")


def test_the_controllers_model_of_the_plant_defaults_to_the_default_motor():
    # One number: a motor re-identified changes the model ACFC and SPALC assume with it.
    motor, spec = MotorParams(), ControllerSpec()
    assert (spec.plant_gain, spec.plant_time_constant_s) == (motor.gain_rad_s_per_v, motor.time_constant_s)


def test_each_law_packs_its_own_slots_and_each_of_its_numbers_reaches_them():
    """A law's parameters land in the slots it claimed, under their own names, and nowhere else."""
    spec = ControllerSpec(kind="rc")
    base = spec.pack(DT)
    claimed = list(PARAMETERS.owners.values())
    assert sorted(i for r in claimed for i in r) == list(range(PARAMETERS.size))  # disjoint, and the whole row
    for law in spec.law_params():
        owner = next(f.name for f in dataclasses.fields(spec) if getattr(spec, f.name) is law)
        for f in dataclasses.fields(law):
            value = getattr(law, f.name)
            if isinstance(value, str):
                continue
            bumped = value * 1.05 if value > 0 else value * 0.95  # inside every range
            changed = dataclasses.replace(spec, **{owner: dataclasses.replace(law, **{f.name: bumped})})
            moved = set(np.flatnonzero(changed.pack(DT) != base))
            assert moved and moved <= set(PARAMETERS.owners[owner]), (owner, f.name, moved)
