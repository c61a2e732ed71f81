"""The batched engine: many students' rigs in one compiled call, none affecting another."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim import (
    ACFCParams,
    AFCParams,
    ControllerSpec,
    FractionalBatch,
    FractionalRigParams,
    Friction,
    LoadSpec,
    Pendulum,
    PIDParams,
    RCParams,
    SessionConfig,
    SMCParams,
    Waveform,
    simulate,
)
from sim.controllers.pid import PID_STATE
from sim.encoder import EncoderParams
from sim.motor import MotorParams
from sim.noise import seed_states
from sim.rigs.fractional.brake import BrakeParams


def classroom() -> list[SessionConfig]:
    """Six different students: different plants, sensors, brakes, controllers and loads."""
    real = FractionalRigParams()
    return [
        SessionConfig(rig=real, controller=ControllerSpec(kind="pid"), reference=Waveform.constant(6.0),
                      load=LoadSpec(profile=Waveform.sine(2.0, 2.0, offset=2.5))),
        SessionConfig(rig=FractionalRigParams(motor=MotorParams(gain_rad_s_per_v=2.0, time_constant_s=0.5),
                                              brake=BrakeParams(mode="physical")),
                      controller=ControllerSpec(kind="afc", afc=AFCParams(3.0, 5.0)), reference=Waveform.constant(4.0),
                      load=LoadSpec(profile=Waveform.sine(1.0, 3.0, offset=1.5))),
        SessionConfig(rig=FractionalRigParams(velocity_source="encoder", computation_delay=True),
                      controller=ControllerSpec(kind="open_loop"), reference=Waveform.chirp(3.0, 1.0, 20.0, 2.0)),
        SessionConfig(rig=real, controller=ControllerSpec(kind="rc", loop="position", rc=RCParams(period_s=1.0)),
                      reference=Waveform.sine(1.0, 2 * math.pi),
                      load=LoadSpec(profile=Waveform.sine(1.0, 4 * math.pi))),
        SessionConfig(rig=FractionalRigParams(velocity_source="encoder", velocity_window=1, computation_delay=True,
                                              encoder=EncoderParams(lines=512)),
                      controller=ControllerSpec(kind="smc", loop="position", smc=SMCParams(law="reduced")),
                      reference=Waveform.constant(math.pi / 2), load=LoadSpec(pendulum=Pendulum(gain_v=2.0))),
        SessionConfig(rig=real, controller=ControllerSpec(kind="acfc", loop="position", acfc=ACFCParams(),
                                                          pid=PIDParams(kp=5.0, ki=0.0, kd=0.5)),
                      reference=Waveform.square(0.0, 2.0, period_s=20.0),
                      load=LoadSpec(friction=Friction("paper", a=1.2, b=1.0, c=0.1))),
    ]


def assert_same_traces(a, b):
    assert a.names == b.names
    for name in a.names:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)


def alone(config: SessionConfig, state: np.uint64) -> FractionalBatch:
    """A batch of one whose session starts from a given noise-generator state."""
    batch = FractionalBatch([config], np.random.default_rng(0))
    batch.rng_state[:] = state
    return batch


def test_every_session_in_a_mixed_batch_runs_as_it_would_alone():
    configs = classroom()
    batch = FractionalBatch(configs, np.random.default_rng(2024))
    states = batch.rng_state.copy()  # the run advances them
    together = batch.run(2.0)
    assert not batch.faulted().any()
    for i, config in enumerate(configs):
        assert_same_traces(together[i], alone(config, states[i]).run(2.0)[0])
    # They did differ from each other: this is not six copies of one run.
    assert len({float(tr["control"][-1]) for tr in together}) == len(configs)


def test_seed_states_are_drawn_in_order_so_a_shorter_batch_shares_its_prefix():
    five, three = seed_states(np.random.default_rng(9), 5), seed_states(np.random.default_rng(9), 3)
    np.testing.assert_array_equal(five[:3], three)
    configs = classroom()
    full = FractionalBatch(configs, np.random.default_rng(9)).run(0.5)
    first_two = FractionalBatch(configs[:2], np.random.default_rng(9)).run(0.5)
    for a, b in zip(full, first_two):
        assert_same_traces(a, b)


def test_same_generator_state_same_noise_different_state_different_noise():
    config = classroom()[0]
    a = alone(config, np.uint64(12345)).run(0.5)[0]
    b = alone(config, np.uint64(12345)).run(0.5)[0]
    c = alone(config, np.uint64(12346)).run(0.5)[0]
    assert_same_traces(a, b)
    assert not np.array_equal(a["velocity"], c["velocity"])


@pytest.mark.parametrize("bad", [
    # A load that runs away: the shaft passes 10⁶ rad/s after about a third of a second.
    LoadSpec(profile=Waveform.ramp(1e7)),
    # A NaN in the load profile.
    LoadSpec(profile=Waveform.constant(math.nan)),
], ids=["runaway-load", "nan-load"])
def test_a_diverging_session_is_frozen_and_the_others_are_untouched(bad):
    good = classroom()[:2]
    sick = SessionConfig(rig=FractionalRigParams(), controller=ControllerSpec(kind="pid"),
                         reference=Waveform.constant(6.0), load=bad)
    batch = FractionalBatch([good[0], sick, good[1]], np.random.default_rng(77))
    states = batch.rng_state.copy()
    out = batch.advance(1000)
    assert batch.faulted().tolist() == [False, True, False]
    rows = out[1]
    finite = np.all(np.isfinite(rows), axis=1)
    first_bad = int(np.argmin(finite))
    assert np.all(np.isnan(rows[first_bad + 1:]))  # frozen: NaN from the fault on
    assert np.all(finite[:first_bad])
    # It stays frozen on the next call too, and costs the others nothing.
    assert np.all(np.isnan(batch.advance(10)[1]))
    for i, state in ((0, states[0]), (2, states[2])):
        np.testing.assert_array_equal(out[i], alone(batch.configs[i], state).advance(1000)[0])


def test_a_nan_setpoint_faults_instead_of_commanding_full_scale():
    # With the converters on, NaN used to round to the DAC's most negative code.
    config = SessionConfig(rig=FractionalRigParams(), controller=ControllerSpec(kind="pid"),
                           reference=Waveform.constant(math.nan))
    batch = FractionalBatch([config], np.random.default_rng(0))
    out = batch.advance(5)
    assert batch.faulted()[0]
    assert not np.any(out[0, :, 4] == -10.0)


def test_configure_mid_run_changes_the_setup_and_keeps_time():
    config = classroom()[0]
    batch = FractionalBatch([config], np.random.default_rng(3))
    first = batch.run(1.0)[0]
    batch.configure(0, SessionConfig(rig=config.rig, controller=config.controller,
                                     reference=Waveform.constant(8.0), load=config.load))
    second = batch.run(1.0)[0]
    assert second["t"][0] == pytest.approx(1.0)
    assert np.all(second["reference"] == 8.0)
    # Same kind of controller: its state carries over, so the two halves are one
    # run with a step in the setpoint (the step placed between two samples).
    stepped = SessionConfig(rig=config.rig, controller=config.controller, load=config.load,
                            reference=Waveform.step(8.0, at_s=0.9995, initial=6.0))
    whole = simulate(stepped, 2.0, seed=3)
    for name in first.names:
        np.testing.assert_array_equal(np.concatenate([first[name], second[name]]), whole[name], err_msg=name)


def test_configure_to_another_controller_kind_starts_it_afresh():
    configs = classroom()
    batch = FractionalBatch(configs[:1], np.random.default_rng(3))
    batch.run(1.0)
    assert batch.ctrl_state[0, PID_STATE.integral] != 0.0
    batch.configure(0, configs[3])  # to repetitive control, which needs a period of memory
    assert np.all(batch.ctrl_state[0] == 0.0)
    assert batch.memory.shape[1] >= 1000
    assert np.isfinite(batch.run(1.5)[0]["control"]).all()


def test_reset_returns_a_session_to_rest_at_zero_and_leaves_the_others(quiet_rig):
    quiet = SessionConfig(rig=quiet_rig(), controller=ControllerSpec(kind="pid"), reference=Waveform.constant(3.0))
    other = classroom()[0]
    batch = FractionalBatch([quiet, other], np.random.default_rng(1))
    first = batch.run(1.0)
    batch.reset(0)
    again = batch.run(1.0)
    assert again[0]["t"][0] == 0.0
    assert_same_traces(first[0], again[0])  # no noise: the very same run
    assert again[1]["t"][0] == pytest.approx(1.0)  # the neighbour carried on
    np.testing.assert_array_equal(again[1]["t"], simulate(other, 2.0, seed=1)["t"][1000:])


def test_engine_refuses_what_it_cannot_do(quiet_rig):
    with pytest.raises(ValueError, match="at least one session"):
        FractionalBatch([], np.random.default_rng(0))
    a = SessionConfig(rig=quiet_rig())
    b = SessionConfig(rig=quiet_rig(sample_period_s=2e-3))
    batch = FractionalBatch([a, b], np.random.default_rng(0))
    with pytest.raises(ValueError, match="one sample period"):
        batch.run(1.0)
    with pytest.raises(ValueError, match="n_steps"):
        batch.advance(-1)
    # advance() handles mixed periods: each session steps by its own dt.
    out = batch.advance(10)
    assert out[0, -1, 0] == pytest.approx(9e-3) and out[1, -1, 0] == pytest.approx(18e-3)
