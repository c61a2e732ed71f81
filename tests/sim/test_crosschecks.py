"""The engine against independent tools: python-control for the linear loop,
scipy's RK45 for the continuous closed loop.

The loop is the paper's: PID 12/4/4 with the derivative ``Kd·s·N/(s+N)``,
N = 20 rad/s, on the measurement; plant 1.52/(1.01 s + 1); the brake load
``d = 2.5 + 2 sin 2t`` V enters at the plant's input. The sim runs it with
ideal sensors (no quantisation, no tach noise, velocity from the state).
"""

from __future__ import annotations

import math

import control as ct
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from sim import ControllerSpec, FractionalBatch, LoadSpec, PIDParams, SessionConfig, Waveform, simulate
from sim.daq import DaqParams
from sim.metrics import lockin, step_info
from sim.motor import MotorParams

KP, KI, KD, N = 12.0, 4.0, 4.0, 20.0
OMEGA = 2.0


def continuous_loop() -> ct.InterconnectedSystem:
    """r and d in; y and e out. u = (Kp + Ki/s)(r − y) − Kd·N·s/(s + N)·y; y = P(u − d)."""
    plant = ct.tf(1.52, [1.01, 1.0], inputs="v", outputs="y")
    pi = ct.tf([KP, KI], [1.0, 0.0], inputs="e", outputs="u_pi")
    deriv = ct.tf([KD * N, 0.0], [1.0, N], inputs="y", outputs="u_d")
    error = ct.summing_junction(["r", "-y"], "e")
    into_plant = ct.summing_junction(["u_pi", "-u_d", "-d"], "v")
    return ct.interconnect([plant, pi, deriv, error, into_plant], inputs=["r", "d"], outputs=["y", "e"])


def loop_gain() -> ct.TransferFunction:
    s = ct.tf("s")
    return ct.tf(1.52, [1.01, 1.0]) * (KP + KI / s + KD * N * s / (s + N))


def whole_periods(t: np.ndarray, count: int) -> np.ndarray:
    period = 2 * math.pi / OMEGA
    return t >= t[-1] + (t[1] - t[0]) - count * period - 1e-9


def test_forced_response_reproduces_the_baseline_afc_ripple(quiet_rig):
    duration = 40.0
    load = Waveform.sine(2.0, OMEGA, offset=2.5)
    config = SessionConfig(rig=quiet_rig(), controller=ControllerSpec(kind="pid"), reference=Waveform.constant(6.0),
                           load=LoadSpec(profile=load))
    tr = simulate(config, duration)
    t = tr["t"]
    lin = ct.forced_response(continuous_loop(), t, np.vstack([np.full_like(t, 6.0), load(t)]))
    e_lin = lin.outputs[1]

    m = whole_periods(t, 5)
    c_sim, s_sim = lockin(t[m], tr["error"][m], OMEGA)
    c_lin, s_lin = lockin(t[m], e_lin[m], OMEGA)
    amp_sim, amp_lin = math.hypot(c_sim, s_sim), math.hypot(c_lin, s_lin)
    # The frequency response says the same: |P/(1 + P·C)| at ω₁ times the 2 V.
    s = 1j * OMEGA
    plant = 1.52 / (1.01 * s + 1)
    expected = 2.0 * abs(plant / (1 + plant * (KP + KI / s + KD * N * s / (s + N))))
    assert amp_lin == pytest.approx(expected, rel=1e-3)
    assert amp_lin == pytest.approx(0.131, abs=5e-4)
    assert amp_sim == pytest.approx(amp_lin, rel=0.01)
    # Same phase too: the sim's extra millisecond of lag is 2 mrad at 2 rad/s.
    assert math.atan2(s_sim, c_sim) == pytest.approx(math.atan2(s_lin, c_lin), abs=0.01)
    assert np.max(np.abs(tr["error"][m] - e_lin[m])) < 0.02 * amp_lin


def test_step_info_of_the_linear_loop_matches_the_sims_step(quiet_rig):
    # 0.5 rad/s keeps the first Kp·e = 6 V inside the ±10 V limits, so the loop is linear.
    setpoint = 0.5
    tr = simulate(SessionConfig(rig=quiet_rig(), controller=ControllerSpec(kind="pid"),
                                reference=Waveform.constant(setpoint)), 15.0)
    t = tr["t"]
    lin = ct.forced_response(continuous_loop(), t, np.vstack([np.full_like(t, setpoint), np.zeros_like(t)]))
    ref = ct.step_info(lin.outputs[0], t, yfinal=setpoint)
    sim = step_info(t, tr["velocity"], setpoint)
    # Times may differ by the sample and the amplifier–armature lag (~1 ms).
    lag = 2e-3 + 1.1e-3
    assert sim.rise_time_s == pytest.approx(ref["RiseTime"], abs=lag)
    assert sim.settling_time_s == pytest.approx(ref["SettlingTime"], abs=lag)
    assert sim.overshoot_pct == pytest.approx(ref["Overshoot"], abs=0.05)
    assert ref["Overshoot"] == pytest.approx(4.25, abs=0.01)


def discrete_loop_gain(dt: float) -> ct.StateSpace:
    """Plant (full motor, ZOH) times the PID's own difference equations; kept in
    state space, where the product of high-order factors stays well conditioned."""
    a, b = MotorParams().state_space()
    plant = ct.c2d(ct.ss(a[:3, :3], b[:3, :1], [[0, 0, 1]], [[0]]), dt, "zoh")
    z = ct.tf([1, 0], [1], dt)
    return plant * (KP + KI * dt / (z - 1) + KD * N * (z - 1) / ((1 + N * dt) * z - 1))


def test_margins_continuous_and_as_sampled():
    gm, pm, _, wc = ct.margin(loop_gain())
    assert math.isinf(gm)  # first-order plant and PID: no phase crossover
    assert pm == pytest.approx(97.6, abs=0.1)
    assert wc == pytest.approx(137.0, abs=0.5)
    dt = 1e-3
    gm_d, pm_d, _, wc_d = ct.margin(discrete_loop_gain(dt))
    # ZOH (dt/2) and the amplifier + armature (≈1.06 ms) cost ω_c × 1.56 ms of phase.
    lag = dt / 2 + sum(-1.0 / p for p in MotorParams().poles() if p < -100.0)
    assert pm_d == pytest.approx(pm - math.degrees(wc_d * lag), abs=1.5)
    assert 10.0 < gm_d < 25.0


@pytest.mark.parametrize("factor", [0.9, 1.1, 1.25])
def test_the_sims_loop_loses_stability_at_the_predicted_gain_margin(quiet_rig, discrete_pid_loop, factor):
    dt = 1e-3
    gm = ct.margin(discrete_loop_gain(dt))[0]
    g = factor * gm
    pid = PIDParams(kp=KP * g, ki=KI * g, kd=KD * g, u_min_v=-1e15, u_max_v=1e15)
    rig = quiet_rig(daq=DaqParams(enabled=False, dac_range_v=1e15), motor=MotorParams(amplifier_limit_v=1e15))
    batch = FractionalBatch([SessionConfig(rig=rig, controller=ControllerSpec(kind="pid", pid=pid),
                                           reference=Waveform.constant(0.1))], np.random.default_rng(0))
    out = batch.advance(2000)[0]
    poles = ct.poles(discrete_pid_loop(dt, pid))
    worst = poles[np.argmax(np.abs(poles))]
    if factor < 1:
        assert not batch.faulted()[0]
        assert abs(worst) < 1.0
        assert np.ptp(out[-500:, 3]) < 1e-3  # settled
        return
    # Beyond the margin the shaft runs away and the engine freezes the session …
    assert batch.faulted()[0]
    u = out[: int(np.argmin(np.all(np.isfinite(out), axis=1))) - 1, 4]
    # … and the mode it ran away in is python-control's pole: growth and frequency.
    grow = slice(len(u) // 3, len(u))
    k = np.arange(len(u))[grow]
    growth = math.exp(np.polyfit(k, np.log(np.abs(u[grow]) + 1e-300), 1)[0])
    assert growth == pytest.approx(abs(worst), rel=2e-3)
    x = u[grow]
    crossings = np.count_nonzero(np.signbit(x[1:]) != np.signbit(x[:-1]))
    assert math.pi * crossings / (len(x) * dt) == pytest.approx(abs(np.angle(worst)) / dt, rel=0.03)


def continuous_pid_rhs(setpoint: float):
    """Full motor (amplifier, armature, rotor) with the continuous PID; states
    [v_amp, i_a, ω, θ, ∫e, filter]. The filtered derivative is Kd·N·(ω − x_f)
    with x_f' = N(ω − x_f)."""
    a, b = MotorParams().state_space()

    def rhs(_t, x):
        omega, integral, filt = x[2], x[4], x[5]
        e = setpoint - omega
        u = KP * e + integral - KD * N * (omega - filt)
        return np.concatenate([a @ x[:4] + b[:, 0] * u, [KI * e, N * (omega - filt)]])

    return rhs


def test_zoh_run_converges_to_the_continuous_loop_as_dt_shrinks(quiet_rig):
    setpoint, duration = 0.5, 3.0
    errors = {}
    for dt in (1e-3, 5e-4):
        tr = simulate(SessionConfig(rig=quiet_rig(sample_period_s=dt), controller=ControllerSpec(kind="pid"),
                                    reference=Waveform.constant(setpoint)), duration)
        sol = solve_ivp(continuous_pid_rhs(setpoint), (0.0, duration), np.zeros(6), method="RK45",
                        t_eval=tr["t"], rtol=1e-10, atol=1e-12, max_step=1e-3)
        assert sol.success
        errors[dt] = float(np.max(np.abs(tr["velocity"] - sol.y[2])))
        # Holding u for a period lags the loop by about dt/2: the error is at most
        # half a sample of the steepest slope, K·Kp·r/τ ≈ 9 rad/s².
        assert errors[dt] <= 0.5 * dt * 1.52 * KP * setpoint / 1.01
    # First order in dt, as a zero-order hold must be.
    assert errors[1e-3] / errors[5e-4] == pytest.approx(2.0, rel=0.1)
