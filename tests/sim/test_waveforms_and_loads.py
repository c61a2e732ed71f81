"""References and loads against their closed forms, in Python and inside a run."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim import ControllerSpec, Friction, LoadSpec, Pendulum, SessionConfig, StatePeriodic, Waveform, simulate
from sim.rigs import RIGS
from sim.rigs.fractional.loads import state_load
from sim.waveforms import MAX_SINES

T = np.linspace(-0.5, 7.5, 1601)


@pytest.mark.parametrize("wave,closed_form", [
    (Waveform.constant(2.5), lambda t: np.full_like(t, 2.5)),
    (Waveform.step(6.0, at_s=1.0, initial=-1.0), lambda t: np.where(t >= 1.0, 6.0, -1.0)),
    (Waveform.sine(2.0, 2.0, offset=2.5, phase_rad=0.3), lambda t: 2.5 + 2.0 * np.sin(2.0 * t + 0.3)),
    (Waveform.sum_of_sines([(1.0, 1.0, 0.0), (0.5, 3.0, 1.0), (0.2, 10.0, -2.0)], offset=0.1),
     lambda t: 0.1 + np.sin(t) + 0.5 * np.sin(3 * t + 1.0) + 0.2 * np.sin(10 * t - 2.0)),
    (Waveform.ramp(0.5, offset=1.0, start_s=2.0), lambda t: 1.0 + np.where(t > 2.0, 0.5 * (t - 2.0), 0.0)),
    (Waveform.chirp(1.5, 1.0, 5.0, duration_s=8.0, offset=0.2),
     lambda t: np.where(t < 0, 0.2, 0.2 + 1.5 * np.sin(1.0 * t + 0.5 * (4.0 / 8.0) * t**2))),
    (Waveform.from_table([(0.0, 0.0), (1.0, 2.0), (3.0, -1.0)]),
     lambda t: np.interp(t, [0.0, 1.0, 3.0], [0.0, 2.0, -1.0])),
], ids=["constant", "step", "sine", "sum-of-sines", "ramp", "chirp", "table"])
def test_waveform_matches_its_closed_form(wave, closed_form):
    np.testing.assert_allclose(wave(T), closed_form(T), rtol=1e-12, atol=1e-12)


def test_square_is_high_for_the_first_duty_of_each_period():
    wave = Waveform.square(0.0, 2.0, period_s=20.0, duty=0.25)
    t = np.array([0.0, 4.9, 5.1, 19.9, 20.0, 24.9, 25.1, 39.9])
    np.testing.assert_array_equal(wave(t), [2.0, 2.0, 0.0, 0.0, 2.0, 2.0, 0.0, 0.0])
    # Over whole periods its mean is low + duty·(high − low).
    dense = np.arange(0.0, 100.0, 0.01)
    assert np.mean(wave(dense)) == pytest.approx(0.5, abs=1e-3)


def test_chirp_sweeps_its_instantaneous_frequency_and_then_holds():
    wave = Waveform.chirp(1.0, 2.0, 20.0, duration_s=4.0)
    # Zero crossings half a local period apart: π/Δt is ω0 + (ω1 − ω0)t/D at the midpoint.
    t = np.arange(0.0, 4.0, 1e-5)
    x = wave(t)
    i = np.nonzero(np.signbit(x[1:]) != np.signbit(x[:-1]))[0]
    crossings = t[i] - x[i] * 1e-5 / (x[i + 1] - x[i])
    mid = 0.5 * (crossings[1:] + crossings[:-1])
    np.testing.assert_allclose(np.pi / np.diff(crossings), 2.0 + 18.0 * mid / 4.0, rtol=2e-3)
    assert wave(5.0)[0] == wave(4.0)[0] == wave(100.0)[0]


def test_table_holds_its_end_values():
    wave = Waveform.from_table([(1.0, 3.0), (2.0, 5.0)])
    np.testing.assert_array_equal(wave(np.array([-1.0, 1.0, 1.5, 2.0, 9.0])), [3.0, 3.0, 4.0, 5.0, 5.0])


def test_a_table_setting_takes_its_points_in_time_order_and_two_at_one_time_are_a_jump():
    # The API's schema cannot ask for ordered times, so the setting orders them (stably: a jump keeps its sense).
    points = RIGS["fractional"].settings["reference.points"].check([[2.0, 5.0], [1.0, 0.0], [1.0, 4.0]])
    assert points == ((1.0, 0.0), (1.0, 4.0), (2.0, 5.0))
    wave = Waveform.from_table(list(points))
    np.testing.assert_array_equal(wave(np.array([0.5, 1.0, 1.5, 2.0])), [0.0, 0.0, 4.5, 5.0])


def test_the_run_uses_the_same_reference(quiet_rig):
    wave = Waveform.sum_of_sines([(1.0, 2.0, 0.0), (0.3, 9.0, 0.5)], offset=3.0)
    tr = simulate(SessionConfig(rig=quiet_rig(), controller=ControllerSpec(kind="pid"), reference=wave), 1.0)
    np.testing.assert_allclose(tr["reference"], wave(tr["t"]), rtol=0, atol=1e-12)


# --- loads ----------------------------------------------------------------------

V = np.linspace(-6.0, 6.0, 241)


def test_paper_friction_is_eq_11():
    a, b, c = 1.2, 1.0, 0.1
    f = Friction("paper", a=a, b=b, c=c)
    expected = a * (2 + np.exp(-b * np.abs(V)) + c * np.abs(V)) * np.sign(V)
    np.testing.assert_allclose(f(V), expected, rtol=1e-13, atol=1e-13)
    # The break-away level either side of zero is 3a = 3.6 V, the level â settles near.
    assert f(1e-9)[0] == pytest.approx(3 * a, rel=1e-8)
    assert f(0.0)[0] == 0.0


def test_coulomb_viscous_and_stribeck_friction():
    cv = Friction("coulomb_viscous", a=0.8, c=0.3)
    np.testing.assert_allclose(cv(V), 0.8 * np.sign(V) + 0.3 * V, rtol=1e-13, atol=1e-13)
    st = Friction("stribeck", a=1.0, b=1.5, c=0.05, stribeck_velocity_rad_s=0.2)
    expected = (1.0 + 0.5 * np.exp(-(V / 0.2) ** 2)) * np.sign(V) + 0.05 * V
    np.testing.assert_allclose(st(V), expected, rtol=1e-13, atol=1e-13)
    # Static level b just off zero, Coulomb a far out.
    assert st(1e-6)[0] == pytest.approx(1.5, rel=1e-6)
    assert st(5.0)[0] - 0.05 * 5.0 == pytest.approx(1.0, rel=1e-12)
    assert np.all(Friction()(V) == 0.0)


def test_state_periodic_and_pendulum_terms():
    x = np.linspace(-10, 10, 81)
    spec = LoadSpec(state_periodic=StatePeriodic(offset=3.0, amplitude=1.5, frequency_per_rad=1.0, phase_rad=0.2))
    row = spec.pack()
    for v in (2.0, -0.5, 0.0):
        got = np.array([state_load(row, xi, v) for xi in x])
        np.testing.assert_allclose(got, (3.0 + 1.5 * np.sin(x + 0.2)) * np.sign(v), rtol=1e-13, atol=1e-13)
    row = LoadSpec(pendulum=Pendulum(gain_v=2.0, offset_rad=math.pi / 2)).pack()
    got = np.array([state_load(row, xi, 1.0) for xi in x])
    np.testing.assert_allclose(got, 2.0 * np.sin(x + math.pi / 2), rtol=1e-13, atol=1e-13)


def test_the_run_applies_the_load_of_the_measured_state(open_loop, quiet_rig):
    # Emulated brake: the disturbance column is the asked load, computed like the
    # rig's software does from the encoder angle and the velocity measurement.
    load = LoadSpec(profile=Waveform.sine(0.5, 3.0), friction=Friction("paper", a=0.4, b=1.0, c=0.1),
                    state_periodic=StatePeriodic(offset=0.2, amplitude=0.1), pendulum=Pendulum(gain_v=0.3))
    config = open_loop(Waveform.sine(6.0, 1.0), quiet_rig(velocity_source="tach"))
    tr = simulate(SessionConfig(rig=config.rig, controller=config.controller, reference=config.reference, load=load),
                  duration_s=3.0)
    row = load.pack()
    expected = (load.profile(tr["t"]) + load.friction(tr["velocity"])
                + np.array([state_load(row, x, v) for x, v in zip(tr["position"], tr["velocity"])]))
    np.testing.assert_allclose(tr["disturbance"], expected, rtol=1e-12, atol=1e-12)
    assert np.ptp(tr["velocity"]) > 2.0  # it really swept through friction's sign change


@pytest.mark.parametrize("build,field", [
    (lambda: Waveform("triangle"), "kind"),
    (lambda: Waveform.square(0.0, 1.0, period_s=0.0), "period_s"),
    (lambda: Waveform.square(0.0, 1.0, period_s=1.0, duty=1.0), "duty"),
    (lambda: Waveform.chirp(1.0, 1.0, 2.0, duration_s=0.0), "duration_s"),
    (lambda: Waveform.sum_of_sines([(1.0, 1.0, 0.0)] * (MAX_SINES + 1)), "sine"),
    (lambda: Waveform.from_table([]), "table"),
    (lambda: Waveform.from_table([(1.0, 1.0), (0.0, 2.0)]), "table times"),
    (lambda: Friction("viscous"), "friction.kind"),
    (lambda: Friction("stribeck", stribeck_velocity_rad_s=0.0), "stribeck_velocity_rad_s"),
], ids=["wave-kind", "square-period", "square-duty", "chirp-duration", "too-many-sines", "empty-table",
        "table-order", "friction-kind", "stribeck-velocity"])
def test_bad_parameters_raise_value_error_naming_the_field(build, field):
    with pytest.raises(ValueError, match=field):
        build()
