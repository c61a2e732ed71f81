"""The dynamic dynamometer's engine: rigid shaft, armatures, current loops, sensors.

Oracles are closed forms of the rigid shaft and the armature, an
independent integrator (RK4) of the same physics, and scaling laws.
"""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from sim.errors import SettingError
from sim.rigs.dynamic.batch import DynamicBatch, DynamicSessionConfig, simulate, simulate_ideal
from sim.rigs.dynamic.loads import BacklashShaftLoad, InertiaLoad, StictionLoad
from sim.rigs.dynamic.lv import LVParams
from sim.rigs.dynamic.params import DCMachineParams, DynamicRigParams, TorqueTransducerParams
from sim.waveforms import Waveform

DT = 1.0e-4


def rig(j_drive=0.1, f_drive=0.001, j_load=0.3, f_load=0.0015, **kw) -> DynamicRigParams:
    return DynamicRigParams(drive=DCMachineParams(current_limit_a=15.0, inertia_kg_m2=j_drive,
                                                  friction_nm_s_per_rad=f_drive, **kw.pop("drive", {})),
                            load=DCMachineParams(current_limit_a=40.0, inertia_kg_m2=j_load,
                                                 friction_nm_s_per_rad=f_load, **kw.pop("load", {})), **kw)


def idle(r: DynamicRigParams, torque_nm: float) -> DynamicSessionConfig:
    """The load machine held at zero current: the drive turns both rotors."""
    return DynamicSessionConfig(rig=r, drive_torque=Waveform.constant(torque_nm), load=None)


@pytest.mark.parametrize("j_drive, j_load, torque", [(0.1, 0.3, 5.0), (0.25, 0.05, -12.0)])
def test_rigid_shaft_without_friction_ramps_at_torque_over_total_inertia(j_drive, j_load, torque):
    tr = simulate(idle(rig(j_drive, 0.0, j_load, 0.0), torque), 1.0)
    t = tr["t"]
    # The deadbeat current loop reaches its reference one period late, ramping:
    # the shaft lags the ideal ramp by half a period of torque. Its back-EMF
    # feedforward uses the speed at the start of each period, so the current
    # falls short by gain·Kt·Δω/2 ≈ 1e-4 of itself.
    expected = torque * (t - DT / 2) / (j_drive + j_load)
    np.testing.assert_allclose(tr["velocity"][1:], expected[1:], rtol=1e-4, atol=abs(torque) * DT / 20)
    np.testing.assert_allclose(tr["drive_torque"][1:], torque, rtol=1e-4)


@pytest.mark.parametrize("f_each", [0.2, 0.05])
def test_rigid_shaft_with_friction_is_first_order_with_time_constant_j_over_f(f_each):
    r = rig(0.1, f_each, 0.3, f_each)
    j, f, torque = 0.4, 2 * f_each, 4.0
    tr = simulate(idle(r, torque), 3.0)
    t = tr["t"][1:] - DT / 2
    expected = torque / f * (1.0 - np.exp(-t * f / j))
    np.testing.assert_allclose(tr["velocity"][1:], expected, rtol=2e-4, atol=1e-5)


def test_exact_engine_agrees_with_an_independent_rk4_of_the_bare_rig():
    config = DynamicSessionConfig(rig=rig(), drive_torque=Waveform.sine(8.0, 6.0), load=None)
    engine = simulate(config, 1.0)
    rk4 = simulate_ideal([config], 1.0)[0]
    # The one physical difference: the idle load machine's current loop lets
    # ~gain·Kt·Δω/2 ≈ 1e-4 A through as the back-EMF rises within a period.
    np.testing.assert_allclose(engine["velocity"], rk4["velocity"], atol=3e-4)
    assert np.max(np.abs(engine["load_current"])) < 5e-4
    np.testing.assert_allclose(engine["drive_current"], rk4["drive_current"], atol=2e-4)


def test_transducer_reads_the_load_rotors_share_of_the_drive_torque():
    r = rig(0.1, 0.0, 0.3, 0.0)
    tr = simulate(idle(r, 8.0), 0.2)
    # Rigid shaft: the drive accelerates the load rotor through the transducer.
    np.testing.assert_allclose(tr["transducer_torque"][2:], 8.0 * 0.3 / 0.4, rtol=1e-4)


def test_transducer_noise_and_quantisation_are_as_specified():
    noisy = rig(transducer=TorqueTransducerParams(noise_nm=0.2))
    tr = simulate(idle(noisy, 8.0), 1.0, seed=3)
    clean = simulate(idle(rig(), 8.0), 1.0)
    assert np.std(tr["transducer_torque"] - clean["transducer_torque"]) == pytest.approx(0.2, rel=0.05)
    np.testing.assert_array_equal(tr["velocity"], clean["velocity"])

    coarse = rig(transducer=TorqueTransducerParams(quantised=True, bits=8))
    lsb = 100.0 / 128
    codes = simulate(idle(coarse, 8.0), 0.1)["transducer_torque"] / lsb
    np.testing.assert_allclose(codes, np.round(codes), atol=1e-9)


def test_drive_current_limit_holds_under_an_excessive_demand():
    tr = simulate(idle(rig(), 60.0), 0.3)
    assert np.max(tr["drive_current"]) <= 15.0 + 1e-3
    assert np.max(tr["drive_current"]) > 15.0 - 1e-2


@pytest.mark.parametrize("limit", [40.0, 12.0])
def test_load_current_limit_holds_when_the_emulation_asks_for_more(limit):
    # A weightless load behind a 0.1 kg·m² drive on a 0.4 kg·m² rig: pushing
    # 20 N·m, the load machine would need 0.3·200 = 60 N·m (44 A).
    r = DynamicRigParams(load=DCMachineParams(current_limit_a=limit, inertia_kg_m2=0.3,
                                              friction_nm_s_per_rad=0.0015))
    config = DynamicSessionConfig(rig=r, drive_torque=Waveform.square(-20.0, 20.0, 1.0),
                                  load=InertiaLoad(0.0, 0.0))
    tr = simulate(config, 1.0)
    assert np.max(np.abs(tr["load_current"])) <= limit + 1e-2
    assert np.max(np.abs(tr["load_current"])) > limit - 0.05
    assert np.max(np.abs(tr["load_command"])) == pytest.approx(1.35 * limit)


def test_bus_voltage_limits_the_current_rise_to_the_armatures_own():
    r = rig(drive={"bus_voltage_v": 5.0})
    tr = simulate(idle(r, 13.5), 0.01)
    i, t = tr["drive_current"], tr["t"]
    rising = i < 9.0
    # Saturated at 5 V from rest: i = (V/R)(1 − e^(−tR/L)); the back-EMF is
    # under 1 % of the bus over these few milliseconds.
    expected = 5.0 / 0.1 * (1.0 - np.exp(-t * 0.1 / 1e-3))
    np.testing.assert_allclose(i[rising], expected[rising], rtol=0.01, atol=1e-3)
    assert np.max(np.abs(tr["drive_voltage"])) == pytest.approx(5.0)
    assert t[np.argmax(i >= 10.0 - 1e-3)] == pytest.approx(-1e-3 / 0.1 * math.log(1 - 10.0 / 50.0), abs=DT)


def test_current_loop_is_deadbeat_when_the_bus_allows():
    tr = simulate(idle(rig(), 13.5), 0.002)
    assert tr["drive_current"][1] == pytest.approx(10.0, abs=1e-3)


def test_observer_poles_sit_at_the_requested_bandwidth():
    for bw in (10.0, 200.0):
        r = DynamicRigParams(speed_source="encoder", observer_bandwidth_rad_s=bw)
        f = np.array([[1.0, DT, DT * DT / 2], [0.0, 1.0, DT], [0.0, 0.0, 1.0]])
        gain = r.observer_gains()[:, None]
        poles = np.linalg.eigvals(f @ (np.eye(3) - gain @ np.array([[1.0, 0.0, 0.0]])))
        np.testing.assert_allclose(np.abs(poles), math.exp(-bw * DT), rtol=1e-4)


def test_encoder_observer_estimates_speed_and_gets_worse_with_coarser_counts():
    errors = []
    for counts in (4096, 1024, 256):
        r = DynamicRigParams(speed_source="encoder", encoder_counts_per_rev=counts)
        tr = simulate(DynamicSessionConfig(rig=r, drive_torque=Waveform.sine(5.0, 4.0), load=InertiaLoad()), 2.0)
        errors.append(np.sqrt(np.mean((tr["measured_velocity"] - tr["velocity"]) ** 2)))
    assert errors[0] < errors[1] < errors[2]
    assert errors[1] < 0.02


def test_sessions_of_a_batch_are_independent_and_keep_their_own_parameters():
    configs = [DynamicSessionConfig(rig=rig(0.1 + 0.05 * i), load=InertiaLoad(0.05 * i, 0.01),
                                    lv=LVParams(speed_gain_per_s=20.0 + 10 * i)) for i in range(4)]
    together = DynamicBatch(configs, np.random.default_rng(0)).run(0.5)
    for config, tr in zip(configs, together):
        alone = simulate(config, 0.5)
        np.testing.assert_array_equal(tr["velocity"], alone["velocity"])
    assert len({float(tr["velocity"][-1]) for tr in together}) == 4


def test_advance_continues_where_it_stopped():
    config = DynamicSessionConfig(rig=rig(), load=BacklashShaftLoad(), lv=LVParams(200.0, 2000.0))
    batch = DynamicBatch([config], np.random.default_rng(0))
    parts = np.concatenate([batch.advance(3000), batch.advance(2000)], axis=1)
    whole = DynamicBatch([config], np.random.default_rng(0)).advance(5000)
    np.testing.assert_array_equal(parts, whole)


def test_stiction_load_holds_below_breakaway_and_slips_above():
    load = StictionLoad(breakaway_torque_nm=6.0, coulomb_torque_nm=4.0)
    held = DynamicSessionConfig(rig=rig(), drive_torque=Waveform.square(-5.0, 5.0, 1.0), load=load)
    assert np.max(np.abs(simulate(held, 2.0)["velocity"])) < 5e-3
    # 8 N·m for 0.5 s, then nothing: slides, decelerates on the Coulomb torque, sticks.
    pulse = DynamicSessionConfig(rig=rig(), drive_torque=Waveform.square(0.0, 8.0, 2.0, duty=0.25), load=load)
    emulated = simulate(pulse, 2.0)
    ideal = simulate_ideal([pulse], 2.0)[0]
    j, f = 0.18, 0.011
    peak = (8.0 - 4.0) / f * (1 - math.exp(-0.5 * f / j))
    assert np.max(ideal["velocity"]) == pytest.approx(peak, rel=2e-3)
    stuck = ideal["velocity"] == 0.0
    assert stuck[ideal["t"] > 1.1].all()
    assert np.max(np.abs(emulated["velocity"][stuck])) < 0.02
    assert np.max(np.abs(emulated["velocity"] - ideal["velocity"])) < 0.08


def test_a_4s_run_at_100us_is_40000_steps():
    # Its speed is measured in benchmarks/sim_throughput.py, not asserted here.
    config = DynamicSessionConfig(load=BacklashShaftLoad(), lv=LVParams(200.0, 2000.0))
    tr = simulate(config, 4.0)
    assert len(tr) == 40_000
    assert np.all(np.isfinite(tr["velocity"]))


@pytest.mark.parametrize("build, name", [
    (lambda: DCMachineParams(current_limit_a=-1.0), "current_limit_a"),
    (lambda: DCMachineParams(friction_nm_s_per_rad=-0.1), "friction_nm_s_per_rad"),
    (lambda: DynamicRigParams(speed_source="tach"), "speed_source"),
    (lambda: DynamicRigParams(sample_period_s=0.5), "sample_period_s"),
    (lambda: TorqueTransducerParams(noise_nm=-1.0), "noise_nm"),
    (lambda: LVParams(g_hat_factor=0.5), "g_hat_factor"),
    (lambda: BacklashShaftLoad(stiffness_nm_per_rad=0.0), "stiffness_nm_per_rad"),
    (lambda: StictionLoad(coulomb_torque_nm=7.0, breakaway_torque_nm=6.0), "coulomb_torque_nm"),
])
def test_bad_parameters_raise_a_value_error_naming_them(build, name):
    with pytest.raises(SettingError, match=name) as info:
        build()
    assert isinstance(info.value, ValueError)
    assert name in info.value.path


def test_sim_does_not_import_the_app_or_labs():
    code = ("import sys, sim.rigs.dynamic.batch, sim.experiments.lv_inertia, sim.experiments.lv_backlash; "
            "bad = [m for m in sys.modules if m.split('.')[0] in ('app', 'labs', 'fastapi', 'viser')]; "
            "print(bad); sys.exit(1 if bad else 0)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr
