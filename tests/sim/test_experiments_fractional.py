"""The five experiments of paper 001, judged from their traces at the papers'
values and at others (a model tuned to one set of numbers fails here)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.experiments import get
from sim.experiments.acfc import end_of_half_period_errors
from sim.experiments.spalc import cycle_maxima
from sim.metrics import lockin


def _run(name, **overrides):
    return get(name).run({k.replace("__", "."): v for k, v in overrides.items()})


# --- AFC ---------------------------------------------------------------------

@pytest.mark.parametrize("overrides", [
    {},
    {"disturbance__omega": 3.0, "disturbance__amplitude": 1.0, "disturbance__phase": 0.5,
     "disturbance__offset": 1.0, "setpoint": 4.0},
    {"rig__brake__mode": "physical"},
], ids=["paper", "other-load", "physical-brake"])
def test_afc_cancels_the_sinusoidal_load(overrides):
    r = _run("afc", **overrides)
    base, afc = r.summary["baseline"], r.summary["afc"]
    assert base["error_amplitude_rad_s"] > 0.02  # the load really disturbs the PID loop
    assert afc["error_amplitude_rad_s"] <= 0.05 * base["error_amplitude_rad_s"]


def test_the_physical_brake_delivers_the_afc_load_nearly_whole():
    # 2.5 + 2 sin 2t V through the coil lag and the brake's hysteresis: the
    # 2 rad/s part the shaft feels, against the 2 V asked for. A single play
    # as wide as the sine gave 59 % at 35° late; the coil's 20 ms alone costs
    # 2.3° (atan(2 · 0.02)).
    tr = _run("afc", rig__brake__mode="physical", duration=30.0).traces["baseline"]
    late = tr["t"] > 30.0 - 5 * math.pi
    d = tr["disturbance"][late]
    c, s = lockin(tr["t"][late], d - np.mean(d), 2.0)
    amplitude, lag = math.hypot(c, s), math.atan2(-c, s)
    assert amplitude >= 0.9 * 2.0
    assert 0.0 < lag < math.radians(5.0)


@pytest.mark.parametrize("omega,amplitude,phase", [(2.0, 2.0, 0.0), (3.0, 1.0, 0.5), (1.0, 3.0, -1.0)])
def test_afc_parameters_converge_to_the_loads_fourier_coefficients(omega, amplitude, phase):
    r = _run("afc", disturbance__omega=omega, disturbance__amplitude=amplitude, disturbance__phase=phase,
             duration=90.0)
    afc = r.summary["afc"]
    # d = A sin(ωt + φ) = A sin φ cos ωt + A cos φ sin ωt
    assert afc["theta1_V"] == pytest.approx(amplitude * math.sin(phase), abs=0.03 * amplitude + 0.01)
    assert afc["theta2_V"] == pytest.approx(amplitude * math.cos(phase), abs=0.03 * amplitude + 0.01)


def test_afc_baseline_ripple_matches_the_linear_loop():
    # Ideal sensors: |P/(1 + C P)| at ω₁ times the load amplitude, C the filtered PID.
    r = _run("afc", rig__daq__enabled=False, rig__encoder__enabled=False, rig__tach__noise_rad_per_s=0.0,
             rig__velocity_source="ideal")
    s = 2j
    plant = 1.52 / (1.01 * s + 1)
    pid = 12 + 4 / s + 4 * s * 20 / (s + 20)
    expected = 2.0 * abs(plant / (1 + pid * plant))
    assert expected == pytest.approx(0.131, abs=0.002)
    assert r.summary["baseline"]["error_amplitude_rad_s"] == pytest.approx(expected, rel=0.01)


def test_afc_gain_zero_is_the_baseline():
    r = _run("afc", afc__gain=0.0)
    assert r.summary["afc"]["error_amplitude_rad_s"] == pytest.approx(r.summary["baseline"]["error_amplitude_rad_s"])
    assert r.summary["afc"]["theta2_V"] == 0.0


# --- Repetitive control -----------------------------------------------------

@pytest.mark.parametrize("overrides", [
    {},
    {"reference__period": 10.0, "disturbance__period": 5.0, "rc__period": 10.0, "duration": 120.0,
     "disturbance__amplitude": 1.0},
], ids=["paper", "faster-periods"])
def test_rc_error_falls_as_cutoff_rises_and_every_variant_is_stable(overrides):
    s = _run("rc", **overrides).summary
    errors = [s[v]["last_period_rms_error_rad"] for v in ("baseline", "rc-wc4", "rc-wc8", "rc-wc16")]
    assert errors[0] > errors[1] > errors[2] > errors[3]
    for v in ("rc-wc4", "rc-wc8", "rc-wc16"):
        assert s[v]["max_qS"] < 1.0
        # stable: the learning loop shrinks the error from its second period to the last
        assert s[v]["last_period_rms_error_rad"] < s[v]["second_period_rms_error_rad"]


def test_rc_at_paper_values_lands_near_the_reference_figures():
    s = _run("rc").summary
    assert s["baseline"]["last_period_rms_error_rad"] == pytest.approx(0.129, rel=0.05)
    assert s["rc-wc4"]["last_period_rms_error_rad"] == pytest.approx(0.018, rel=0.15)
    assert s["rc-wc8"]["max_qS"] == pytest.approx(0.70, abs=0.06)


def test_rc_learns_only_with_the_right_period():
    matched = _run("rc", duration=120.0).summary["rc-wc8"]["last_period_rms_error_rad"]
    wrong = _run("rc", duration=120.0, rc__period=17.0).summary["rc-wc8"]["last_period_rms_error_rad"]
    assert wrong > 3 * matched


# --- ACFC -------------------------------------------------------------------

@pytest.mark.parametrize("overrides", [
    {},
    {"friction__a": 0.6, "friction__c": 0.3},
    {"friction__a": 1.5, "friction__b": 3.0, "square__period": 16.0},
], ids=["paper", "light-friction", "heavy-friction"])
def test_acfc_shrinks_the_end_of_half_period_error_tenfold(overrides):
    s = _run("acfc", **overrides).summary
    assert s["baseline"]["end_error_mean_rad"] > 0.01
    assert s["acfc"]["end_error_mean_rad"] * 10 <= s["baseline"]["end_error_mean_rad"]


@pytest.mark.parametrize("a", [1.2, 0.6])
def test_acfc_estimate_converges_inside_the_frictions_range(a):
    r = _run("acfc", friction__a=a)
    tr = r.traces["acfc"]
    half = 10.0
    t = tr["t"]
    # Converged: â, averaged over each half period, no longer moves. (At a
    # standstill tach ripple still nudges it; the average is what settles.)
    estimates = np.array([tr["a_hat"][(t >= k * half) & (t < (k + 1) * half)].mean() for k in (4, 5, 6, 7)])
    assert np.ptp(estimates) < 0.05 * a
    # f(v) = a(2 + e^(−b|v|) + c|v|) lies between 2a and 3a at the speeds of this run
    assert 2 * a <= estimates[-1] <= 3 * a * 1.02


def test_acfc_end_errors_helper_picks_the_sample_before_each_switch():
    tr = _run("acfc", duration=20.0).traces["baseline"]
    errs = end_of_half_period_errors(tr, 10.0)
    assert len(errs) == 2
    i = np.searchsorted(tr["t"], 10.0) - 1
    assert errs[0] == abs(tr["error"][i])


# --- SPALC ------------------------------------------------------------------

@pytest.mark.parametrize("overrides", [
    {},
    {"load__offset": 2.0, "load__amplitude": 1.0, "reference__period": 30.0, "duration": 300.0},
    {"load__frequency": 2.0, "reference__amplitude": 4.0},
], ids=["paper", "lighter-slower", "finer-spatial-period"])
def test_spalc_error_decays_cycle_by_cycle_while_pd_does_not(overrides):
    r = _run("spalc", **overrides)
    period = float(r.params["reference.period"])
    pd = cycle_maxima(r.traces["pd"], period)
    sp = cycle_maxima(r.traces["spalc"], period)
    assert len(sp) >= 10
    assert pd[-1] > 0.9 * pd[1]  # PD's error repeats every cycle
    assert sp[-1] < 0.1 * sp[0]
    assert sp[-1] < 0.1 * pd[-1]
    # decays, cycle by cycle, over the first half of the run
    assert np.all(np.diff(sp[: len(sp) // 2]) < 0)


def test_spalc_without_learning_gain_is_pd():
    s = _run("spalc", spalc__gain=0.0, duration=40.0).summary
    assert s["spalc"]["last_cycle_max_error_rad"] == pytest.approx(s["pd"]["last_cycle_max_error_rad"])


# --- SMC --------------------------------------------------------------------

@pytest.mark.parametrize("overrides", [{}, {"pendulum__gravity": 1.0, "smc__kc": 1.0}, {"target": 1.0}],
                         ids=["paper", "lighter-pendulum", "other-target"])
def test_both_smc_laws_settle_within_4s_and_the_reduced_law_halves_the_switching(overrides):
    s = _run("smc", **overrides).summary
    for v in ("smc", "smc-reduced"):
        assert s[v]["settling_time_5pct_s"] <= 4.0
    ratio = s["smc-reduced"]["switching_p2p_V"] / s["smc"]["switching_p2p_V"]
    assert 0.4 <= ratio <= 0.65
    assert s["smc"]["switch_rate_hz"] > 10  # it chatters: unmodelled dynamics are in the loop


def test_a_steeper_sliding_surface_settles_faster():
    slow = _run("smc", smc__a1=1.0).summary["smc"]["settling_time_5pct_s"]
    fast = _run("smc", smc__a1=2.0).summary["smc"]["settling_time_5pct_s"]
    assert fast < 0.8 * slow


def test_smc_switching_amplitude_follows_the_gain():
    s = _run("smc", smc__k=3.0).summary
    assert s["smc"]["switching_p2p_V"] == pytest.approx(6.0, abs=0.1)


# --- keys that must change the run -------------------------------------------

@pytest.mark.parametrize("name,variant,key,value,column", [
    ("afc", "baseline", "setpoint", 4.0, "velocity"),
    ("afc", "baseline", "disturbance.offset", 1.0, "control"),
    ("afc", "baseline", "rig.sample_period_s", 2e-3, "control"),
    ("afc", "baseline", "seed", 7, "velocity"),
    ("afc", "afc", "afc.gain", 3.0, "theta2"),
    ("afc", "baseline", "rig.brake.mode", "physical", "disturbance"),
    ("afc", "baseline", "rig.tach.noise_rad_per_s", 0.05, "velocity"),
    ("rc", "rc-wc8", "reference.period", 10.0, "reference"),
    ("rc", "rc-wc8", "disturbance.period", 5.0, "disturbance"),
    ("rc", "rc-wc8", "rc.period", 2.0, "control"),
    ("acfc", "baseline", "friction.a", 0.5, "control"),
    ("acfc", "baseline", "friction.b", 3.0, "control"),
    ("acfc", "baseline", "friction.c", 1.0, "control"),
    ("acfc", "baseline", "square.amplitude", 1.0, "reference"),
    ("acfc", "baseline", "square.period", 4.0, "reference"),
    ("spalc", "spalc", "spalc.gain", 1.0, "control"),
    ("spalc", "pd", "reference.period", 10.0, "reference"),
    ("smc", "smc", "smc.a1", 2.0, "control"),
    ("smc", "smc", "smc.k", 3.0, "control"),
])
def test_every_named_key_changes_the_run(name, variant, key, value, column):
    short = {"duration": 5.0}
    a = get(name).run(short).traces[variant][column]
    b = get(name).run({**short, key: value}).traces[variant][column]
    assert len(a) != len(b) or not np.array_equal(a, b)


def test_the_brakes_hysteresis_reach_changes_a_physical_run():
    physical = {"duration": 5.0, "rig.brake.mode": "physical"}
    a = get("afc").run(physical).traces["baseline"]["disturbance"]
    b = get("afc").run({**physical, "rig.brake.hysteresis_current_fraction": 0.2}).traces["baseline"]["disturbance"]
    assert not np.array_equal(a, b)


def test_lockin_of_the_afc_disturbance_recovers_its_coefficients():
    tr = _run("afc", duration=10 * math.pi).traces["afc"]
    c, s = lockin(tr["t"], tr["disturbance"] - 2.5, 2.0)
    assert (c, s) == (pytest.approx(0.0, abs=0.01), pytest.approx(2.0, abs=0.01))
