"""BoardRig is sim.batch's interface for one physical row, and it closes the loop like the simulator."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from hardware import SafetyLimits, connect
from hardware.emulator import EmulatorProcess
from hardware.realtime import UNMEASURED
from sim import PIDParams, simulate
from sim.rigs.fractional.batch import COLUMNS

from .conftest import TOLERANT, collect, speed_step, wait_for

ROOT = Path(__file__).resolve().parents[2]
C = {name: i for i, name in enumerate(COLUMNS)}


def rise_time_s(t: np.ndarray, y: np.ndarray, final: float) -> float:
    """10 → 90 % of the final value, from the first crossings."""
    return float(t[np.argmax(y >= 0.9 * final)] - t[np.argmax(y >= 0.1 * final)])


def test_a_pid_speed_step_on_the_emulated_board_matches_the_simulator(emulator):
    """Same config, same law code: the rise time and the final speed agree within what the sensors add
    (tach noise σ = 0.01 rad/s, a 12-bit ADC step of 9.8 mrad/s, the quantised DAC)."""
    config = speed_step(6.0)
    sim = simulate(config, 3.0, seed=9)
    with connect(emulator.address, config, **TOLERANT) as rig:
        rows = collect(rig, 3000)[:3000]
        timing = rig.timing()
    assert len(rows) == 3000
    t, v = rows[:, C["t"]], rows[:, C["velocity"]]
    np.testing.assert_allclose(t, np.arange(3000) * 1e-3, atol=1e-12)  # one row per 1 ms sample
    sim_v = sim["velocity"]
    # The paper's PID overshoots by about 3 % and settles over seconds; both traces do the same.
    final_hw, final_sim = v[-500:].mean(), sim_v[-500:].mean()
    assert 6.0 < final_sim < 6.3
    assert abs(final_hw - final_sim) < 0.05
    # Sample by sample the two stay within the noise the sensors feed back through the loop.
    assert np.abs(v - sim_v).max() < 0.15
    assert v[-500:].std() == pytest.approx(sim_v[-500:].std(), rel=0.5)
    tr_hw, tr_sim = rise_time_s(t, v, 6.0), rise_time_s(sim["t"], sim_v, 6.0)
    assert 0.2 < tr_sim < 1.5
    # A crossing moves by the reading's noise over the slope there: 3σ of the tach's noise at the 90 % point
    # (the slowest crossing), plus a sample each side.
    at_90 = int(np.argmax(sim_v >= 5.4))
    slope = (sim_v[at_90 + 20] - sim_v[at_90 - 20]) / 0.04
    assert abs(tr_hw - tr_sim) <= 3 * config.rig.tach.noise_rad_per_s / slope + 2e-3
    # The command history agrees too: saturated at first, then settling.
    assert rows[:20, C["control"]].max() == pytest.approx(10.0, abs=0.01)
    assert abs(rows[-500:, C["control"]].mean() - sim["control"][-500:].mean()) < 0.1
    assert timing.samples >= 2900 and timing.lost_frames == 0 and timing.free_running


def test_it_is_the_batch_interface_for_one_row(emulator):
    config = speed_step(3.0)
    with connect(emulator.address, config, **TOLERANT) as rig:
        assert rig.n_sessions == 1 and rig.configs == [config]
        assert rig.take([0]) is rig
        with pytest.raises(TypeError, match="one physical rig: it cannot join"):
            rig.joined([rig])
        with pytest.raises(IndexError):
            rig.take([0, 0])
        with pytest.raises(IndexError):
            rig.configure(1, config)
        rows = collect(rig, 400)
        assert rows.shape[1] == len(COLUMNS) and rig.faulted().tolist() == [False]
        for name in UNMEASURED:  # what a board cannot measure is not made up
            assert np.isnan(rows[:, C[name]]).all(), name
        assert np.isfinite(rows[:, [C["t"], C["position"], C["velocity"], C["control"], C["loadcell_force"]]]).all()
        assert np.all(np.diff(rows[:, C["t"]]) > 0)
        # A new setpoint from the next period; the shaft and the clock carry on.
        rig.configure(0, speed_step(5.0))
        later = collect(rig, 1500)
        assert later[0, C["t"]] > rows[-1, C["t"]]
        assert later[-1, C["reference"]] == 5.0
        assert 4.0 < later[-200:, C["velocity"]].mean() < 5.3  # on its way from below 3 to 5 rad/s
        # reset: t = 0 and the encoder's zero here, fresh controller; the next rows start there.
        rig.reset(0)
        after = collect(rig, 2000)
        assert after[0, C["t"]] == 0.0 and after[0, C["position"]] == 0.0
        assert np.all(np.diff(after[:, C["t"]]) > 0)
        status = rig.status()
        assert status.link == "running" and status.board["encoder_lines"] == 1024 and status.fault is None
        assert 0 < status.timing.latency_p50_s <= status.timing.latency_p99_s < 0.05
    # Closed: the board is idle, motor 0 V, brake released.
    board = emulator.outputs()
    assert (board["state"], board["motor_v"], board["brake_coil_v"]) == ("idle", 0.0, 0.0)


def test_limits_clamp_every_command_outside_them_and_say_so(emulator):
    limits = SafetyLimits(motor_voltage_max_v=3.0)
    with connect(emulator.address, speed_step(6.0), limits, **TOLERANT) as rig:
        rows = collect(rig, 1500)
        status = rig.status()
    assert np.abs(rows[:, C["control"]]).max() <= 3.0  # what the DAC held: never above the limit
    assert rows[:, C["control"]].max() == pytest.approx(3.0, abs=5e-3)
    # 3 V holds the shaft at K·3 V = 4.6 rad/s at most, short of the 6 rad/s asked.
    assert rows[-200:, C["velocity"]].mean() < 4.7
    assert status.clamps >= 1000 and status.clamp_counts["motor_voltage_max_v"] >= 1000
    assert "clamped to 3.000 V" in status.last_clamp and "motor_voltage_max_v = 3" in status.last_clamp


def test_the_rig_is_stopped_when_the_server_process_exits_without_closing_it(emulator):
    script = textwrap.dedent(f"""
        import os, sys, time
        sys.path.insert(0, {str(ROOT)!r})
        from hardware import connect
        from sim import ControllerSpec, SessionConfig, Waveform
        if __name__ == "__main__":
            rig = connect({emulator.address!r}, SessionConfig(controller=ControllerSpec(kind="open_loop"),
                                                              reference=Waveform.constant(2.0)))
            time.sleep(0.3)
            print("running", flush=True)
            os._exit(0) if sys.argv[1] == "kill" else sys.exit(0)
    """)
    for how in ("exit", "kill"):  # atexit closes the rig; a dead parent's pipe tells the loop
        out = subprocess.run([sys.executable, "-c", script, how], capture_output=True, text=True, timeout=60,
                             cwd=ROOT)
        assert "running" in out.stdout, out.stderr
        assert wait_for(lambda: emulator.outputs()["state"] != "running", 3.0), how
        board = emulator.outputs()
        assert (board["motor_v"], board["brake_coil_v"]) == (0.0, 0.0), how


def test_a_reference_beyond_the_speed_limit_is_held_at_it():
    limits = SafetyLimits(speed_max_rad_s=4.0)
    config = replace(speed_step(8.0), controller=replace(speed_step().controller, pid=PIDParams(kp=2.0, ki=2.0)))
    with EmulatorProcess("tcp", seed=2, free_running=True) as emulator, \
            connect(emulator.address, config, limits, **TOLERANT) as rig:
        rows = collect(rig, 3000)
        status = rig.status()
    assert status.fault is None, status.fault  # held below the board's overspeed trip
    assert rows[-500:, C["velocity"]].max() < 4.0 + 0.1
    assert status.clamp_counts["speed_max_rad_s"] > 100


def test_a_new_control_period_reconfigures_the_board_and_the_clock_carries_on(emulator):
    config = speed_step(3.0)
    with connect(emulator.address, config, **TOLERANT) as rig:
        first = collect(rig, 200)
        slower = replace(config, rig=replace(config.rig, sample_period_s=2e-3))
        rig.configure(0, slower)
        later = collect(rig, 600)
        assert rig.status().timing.period_s == 2e-3 and not rig.faulted()[0]
    steps = np.diff(np.concatenate([first, later])[:, C["t"]])
    assert np.all(steps > 0)
    np.testing.assert_allclose(steps[-100:], 2e-3, rtol=1e-9)  # the board ticks at 2 ms now


def test_on_a_board_with_its_own_clock_the_loop_measures_its_jitter():
    with EmulatorProcess("tcp", seed=6) as clocked, connect(clocked.address, speed_step(2.0), **TOLERANT) as rig:
        assert not rig.status().board["free_running"]
        wait_for(lambda: False, 0.6)
        timing = rig.status().timing
        rows = rig.advance(0)[0]
    assert 300 < len(rows) < 800  # about one a millisecond of wall time
    assert timing.samples > 300 and not timing.free_running
    assert 0.0 <= timing.jitter_p50_s <= timing.jitter_p99_s and timing.jitter_p50_s < 1e-3
    assert timing.latency_p50_s < 1e-3
    # Over TCP too the commands make their ticks: with Nagle on (pyserial's socket:// default) every one
    # waited for the board's next frame and missed (3001 of 2987 periods, measured); now a few per cent.
    assert timing.missed_deadlines < timing.samples // 4, timing.as_dict()


def test_a_real_rig_records_the_dead_weights_its_student_declares(emulator):
    """A board cannot weigh what hangs on its arm: the row carries the declared m g L, the cell measures it."""
    from sim.loadcell import CalibrationArm

    base = speed_step(0.0)
    arm = CalibrationArm(arm_m=0.15, mass_kg=1.0)
    config = replace(base, rig=replace(base.rig, calibration=arm))
    with connect(emulator.address, config, **TOLERANT) as rig:
        rows = collect(rig, 200)[:200]
    np.testing.assert_array_equal(rows[:, C["calibration_torque"]], arm.torque_nm)
