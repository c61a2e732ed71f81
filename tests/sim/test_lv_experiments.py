"""The dynamic dynamometer's experiments (paper 000): LV-emulated loads against real ones.

Oracles: the desired systems' closed forms (the first-order load's
exponential, the free drive crossing the backlash gap), the paper's and the
re-simulation's figures at the defaults, a scaling law of the backlash
shaft, and the one-sample lag that bounds any emulation that learns the
drive's torque from its measured current.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from app.cli import main
from sim.experiments import get
from sim.metrics import flat_intervals

DT = 1.0e-4
INERTIA = get("lv-inertia")
BACKLASH = get("lv-backlash")


def lag_bound(j_total: float, swing_nm: float = 20.0, j_rig: float = 0.4) -> float:
    """Speed error of one period in which the load machine has not yet seen a
    drive-torque swing: the rig accelerates at ΔT/J_rig instead of ΔT/J_T."""
    return swing_nm * DT * abs(1.0 / j_total - 1.0 / j_rig)


@pytest.fixture(scope="module")
def inertia_default():
    return INERTIA.run()


@pytest.fixture(scope="module")
def backlash_default():
    return BACKLASH.run()


@pytest.mark.parametrize("load_j, load_f", [(0.08, 0.01), (0.2, 0.05), (0.5, 0.02)])
def test_lv_emulates_the_inertial_load_within_the_lag_bound_and_the_current_limit(load_j, load_f):
    result = INERTIA.run({"load.J": load_j, "load.f": load_f})
    em, ideal = result.summary["emulated"], result.summary["ideal"]
    assert em["max_speed_error_rad_s"] <= 0.08
    # Beyond the unavoidable sample of lag, the LV recovery adds little.
    assert em["max_speed_error_rad_s"] <= 1.5 * lag_bound(0.1 + load_j)
    assert em["peak_load_current_a"] <= 40.0
    assert em["time_at_load_limit_s"] == 0.0
    assert em["peak_load_current_a"] == pytest.approx(ideal["peak_load_current_a"], rel=0.05)
    # The drive feels the desired load: the transducer's torque fits J ω' + f ω.
    assert em["apparent_load_J_kg_m2"] == pytest.approx(load_j, rel=0.01, abs=1e-4)
    assert em["apparent_load_f_nm_s_per_rad"] == pytest.approx(load_f, rel=0.02)


def test_inertia_defaults_match_the_papers_figures(inertia_default):
    em = inertia_default.summary["emulated"]
    assert em["max_speed_error_rad_s"] < 0.01
    assert em["max_position_error_rad"] < 1e-3
    # J_T = 0.18 < J_rig = 0.4: accelerating, the load machine pushes with the drive.
    tr = inertia_default.traces["emulated"]
    accelerating = (tr["t"] > 0.05) & (tr["t"] < 0.95)
    assert np.all(tr["load_torque"][accelerating] > 0.0)
    assert np.all(tr["drive_torque"][accelerating] > 0.0)


def test_ideal_inertial_load_is_the_closed_form_exponential(inertia_default):
    tr = inertia_default.traces["ideal"]
    j, f, torque = 0.18, 0.011, 10.0
    first = (tr["t"] > 0) & (tr["t"] <= 1.0)
    t = tr["t"][first] - DT / 2
    expected = torque / f * (1.0 - np.exp(-t * f / j))
    np.testing.assert_allclose(tr["velocity"][first], expected, rtol=2e-4, atol=1e-5)


def test_inertia_tracking_with_the_encoder_is_worse_but_within_the_papers_axis(inertia_default):
    encoder = INERTIA.run({"rig.speed_source": "encoder"}).summary["emulated"]
    assert encoder["max_speed_error_rad_s"] <= 0.08
    assert encoder["max_speed_error_rad_s"] > inertia_default.summary["emulated"]["max_speed_error_rad_s"]


def test_backlash_shaft_torque_is_exactly_zero_exactly_while_the_gap_is_open(backlash_default):
    alpha = 0.02
    for variant in ("emulated", "ideal"):
        tr = backlash_default.traces[variant]
        gap_open = np.abs(tr["gap"]) < alpha
        assert gap_open.any() and (~gap_open).any()
        assert np.all(tr["shaft_torque"][gap_open] == 0.0)
        assert np.all(tr["shaft_torque"][np.abs(tr["gap"]) > alpha] != 0.0)


def test_backlash_defaults_give_the_re_simulations_flat_intervals(backlash_default):
    ideal = backlash_default.traces["ideal"]
    intervals = flat_intervals(ideal["t"], ideal["shaft_torque"])
    assert 19 <= len(intervals) <= 23
    # From rest the drive crosses the gap alone: α = ½ (T/J_d) t².
    assert intervals[0].length_s == pytest.approx(math.sqrt(2 * 0.02 * 0.1 / 10.0), abs=2 * DT)
    # Before the first torque reversal the gap reopens once a shaft oscillation.
    before = [iv.length_s for iv in intervals if iv.end_s < 1.0]
    assert len(before) >= 4
    assert all(0.019 <= length <= 0.044 for length in before)
    assert 15.0 < backlash_default.summary["ideal"]["peak_shaft_torque_nm"] < 19.0


def test_emulated_backlash_opens_and_closes_its_gap_with_the_real_one(backlash_default):
    em, ideal = (backlash_default.traces[v] for v in ("emulated", "ideal"))
    a = flat_intervals(em["t"], em["shaft_torque"])
    b = flat_intervals(ideal["t"], ideal["shaft_torque"])
    assert len(a) == len(b)
    np.testing.assert_allclose([iv.start_s for iv in a], [iv.start_s for iv in b], atol=1e-3)
    np.testing.assert_allclose([iv.length_s for iv in a], [iv.length_s for iv in b], atol=1e-3)
    summary = backlash_default.summary["emulated"]
    assert summary["max_speed_error_rad_s"] <= 0.08
    assert summary["peak_load_current_a"] <= 40.0
    # The drive feels the model: the transducer reads its shaft torque.
    assert summary["transducer_vs_model_rms_nm"] < 0.5


def test_wider_backlash_means_longer_and_fewer_flat_intervals(backlash_default):
    wide = BACKLASH.run({"backlash.alpha": 0.04})
    base = backlash_default.summary["ideal"]
    base_median = np.median([iv.length_s for iv in flat_intervals(backlash_default.traces["ideal"]["t"],
                                                                   backlash_default.traces["ideal"]["shaft_torque"])])
    for variant in ("emulated", "ideal"):
        s = wide.summary[variant]
        assert s["flat_intervals"] < base["flat_intervals"]
        lengths = [iv.length_s for iv in flat_intervals(wide.traces[variant]["t"],
                                                        wide.traces[variant]["shaft_torque"])]
        assert lengths[0] == pytest.approx(math.sqrt(2 * 0.04 * 0.1 / 10.0), abs=2 * DT)
        assert np.median(lengths) > 1.2 * base_median
    assert wide.summary["emulated"]["flat_intervals"] == wide.summary["ideal"]["flat_intervals"]


def test_backlash_timing_depends_on_alpha_over_torque_only():
    # x, θ scale with T while α does not: halving T is doubling α.
    half_torque = BACKLASH.run({"drive.amplitude": 5.0, "duration": 2.0}).traces["ideal"]
    double_gap = BACKLASH.run({"backlash.alpha": 0.04, "duration": 2.0}).traces["ideal"]
    a = flat_intervals(half_torque["t"], half_torque["shaft_torque"])
    b = flat_intervals(double_gap["t"], double_gap["shaft_torque"])
    assert len(a) == len(b)
    np.testing.assert_allclose([iv.length_s for iv in a], [iv.length_s for iv in b], atol=2 * DT)


def test_a_stiffer_shaft_rings_faster_and_opens_the_gap_more_often(backlash_default):
    stiff = BACKLASH.run({"shaft.K": 200.0, "rig.load.current_limit_a": 200.0, "duration": 2.0})
    base = [iv for iv in flat_intervals(backlash_default.traces["ideal"]["t"],
                                        backlash_default.traces["ideal"]["shaft_torque"]) if iv.end_s < 2.0]
    # Four times the stiffness, twice the ringing frequency: about twice the gaps.
    assert stiff.summary["ideal"]["flat_intervals"] > 1.5 * len(base)
    assert stiff.summary["emulated"]["flat_intervals"] == stiff.summary["ideal"]["flat_intervals"]
    assert stiff.summary["emulated"]["max_speed_error_rad_s"] <= 0.08


def test_a_shaft_the_load_machine_cannot_follow_is_reported_not_hidden():
    # K = 200 needs ~130 A of the 40 A machine: the emulation saturates and fails.
    result = BACKLASH.run({"shaft.K": 200.0, "duration": 2.0})
    assert result.summary["ideal"]["peak_load_current_a"] > 40.0
    assert result.summary["emulated"]["time_at_load_limit_s"] > 0.0
    assert result.summary["emulated"]["max_speed_error_rad_s"] > 0.08
    assert result.summary["emulated"]["peak_load_current_a"] <= 40.0 + 1e-2


ALTERNATIVES = {
    "duration": 1.0, "rig.sample_period_s": 2e-4, "seed": 7, "drive.amplitude": 6.0, "drive.period": 1.0,
    "rig.drive.inertia_kg_m2": 0.15, "rig.drive.friction_nm_s_per_rad": 0.05, "rig.drive.current_limit_a": 5.0,
    "rig.drive.resistance_ohm": 0.3, "rig.drive.inductance_h": 3e-3, "rig.drive.torque_const_nm_per_a": 1.0,
    "rig.drive.bus_voltage_v": 30.0,
    "rig.load.inertia_kg_m2": 0.5, "rig.load.friction_nm_s_per_rad": 0.05, "rig.load.current_limit_a": 8.0,
    "rig.load.resistance_ohm": 0.3, "rig.load.inductance_h": 3e-3, "rig.load.torque_const_nm_per_a": 1.0,
    "rig.load.bus_voltage_v": 30.0,
    "rig.speed_source": "encoder", "rig.encoder_counts_per_rev": 256, "rig.observer_bandwidth_rad_s": 40.0,
    "rig.transducer.noise_nm": 0.3, "rig.transducer.quantised": True, "rig.transducer.bits": 6,
    "rig.transducer.range_nm": 20.0,
    "lv.g_hat_factor": 3.0, "load.J": 0.15, "load.f": 0.05, "lv.gain": 10.0, "lv.angle_gain": 300.0,
    "shaft.K": 80.0, "backlash.alpha": 0.01,
}
#: Keys that only act through another: the encoder's through the encoder
#: source, the seed through the transducer's noise, the converter's through quantising.
CONTEXT = {"rig.encoder_counts_per_rev": {"rig.speed_source": "encoder"},
           "rig.observer_bandwidth_rad_s": {"rig.speed_source": "encoder"},
           "seed": {"rig.transducer.noise_nm": 0.3},
           "rig.transducer.bits": {"rig.transducer.quantised": True},
           "rig.transducer.range_nm": {"rig.transducer.quantised": True}}


def _fingerprint(result) -> list[np.ndarray]:
    return [tr[c] for _, tr in sorted(result.traces.items()) for c in sorted(tr.names)]


@pytest.mark.parametrize("experiment", [INERTIA, BACKLASH], ids=lambda e: e.name)
def test_every_named_key_changes_the_run(experiment):
    keys = {p.path for p in experiment.parameters}
    assert keys <= set(ALTERNATIVES), f"no alternative value for {keys - set(ALTERNATIVES)}"
    assert {"load.J", "load.f", "duration", "rig.sample_period_s", "seed"} <= keys
    for key in sorted(keys):
        base = {"duration": 1.2, **CONTEXT.get(key, {})}
        before = _fingerprint(experiment.run(base))
        after = _fingerprint(experiment.run({**base, key: ALTERNATIVES[key]}))
        same = len(before) == len(after) and all(
            a.shape == b.shape and np.array_equal(a, b, equal_nan=True) for a, b in zip(before, after))
        assert not same, f"{experiment.name}: changing {key} left the run unchanged"


def test_bad_keys_and_values_name_the_key():
    from sim.experiments import SettingError

    with pytest.raises(SettingError, match="shaft.K"):
        BACKLASH.run({"shaft.K": -1.0})
    with pytest.raises(SettingError, match="lv.g_hat_factor"):
        INERTIA.run({"lv.g_hat_factor": 0.3})
    with pytest.raises(SettingError, match="no.such"):
        INERTIA.run({"no.such": 1})


@pytest.mark.parametrize("name", ["lv-inertia", "lv-backlash"])
def test_cli_prints_the_table_and_writes_both_variants(name, tmp_path, capsys):
    assert main(["experiment", name, "--set", "duration=0.5", "--csv", str(tmp_path)]) == 0
    printed = capsys.readouterr().out
    assert "max_speed_error_rad_s" in printed and "emulated" in printed and "ideal" in printed
    header = (tmp_path / "emulated.csv").read_text().splitlines()[0]
    assert header.startswith("t [s],drive_torque [N·m],load_torque [N·m]")
    assert len((tmp_path / "ideal.csv").read_text().splitlines()) == 5001
