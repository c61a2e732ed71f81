"""What the controller sees: encoder counts, tach lag and ripple, 12-bit converters, timing.

Each test switches on one imperfection of the real rig on top of ideal sensors
and checks the figure a student would compute from a trace: 1.534 mrad a
count, 1.53 rad/s per count at 1 kHz, a 7 ms tach lag, 4.88 mV a code.
"""

from __future__ import annotations

import math
from dataclasses import replace

import control as ct
import numpy as np
import pytest

from sim import ControllerSpec, FractionalBatch, FractionalRigParams, PIDParams, SessionConfig, Waveform, simulate
from sim.daq import INPUT_RANGES_V, DaqParams, quantise
from sim.encoder import EncoderParams, measure_angle
from sim.tachometer import TachParams

DT = 1e-3
COUNT_RAD = 2 * math.pi / 4096


# --- encoder -------------------------------------------------------------------

def test_encoder_has_4096_counts_of_1_534_mrad():
    enc = EncoderParams()
    assert enc.counts_per_rev == 4096
    assert enc.resolution_rad == pytest.approx(1.534e-3, abs=1e-6)
    assert measure_angle(2.5 * COUNT_RAD, COUNT_RAD, True) == COUNT_RAD * 2
    assert measure_angle(-0.5 * COUNT_RAD, COUNT_RAD, True) == -COUNT_RAD
    assert measure_angle(0.123, COUNT_RAD, False) == 0.123


@pytest.mark.parametrize("volts", [3.0, -3.0])
def test_reported_angle_is_a_whole_number_of_counts_below_the_true_angle(quiet_rig, open_loop, volts):
    tr = simulate(open_loop(volts, quiet_rig()), duration_s=2.0)
    counts = tr["position"] / COUNT_RAD
    np.testing.assert_allclose(counts, np.round(counts), rtol=0, atol=1e-6)
    # A row's true angle is the state at the end of its period, the next row's sample.
    truth = tr["theta"][:-1]
    shown = tr["position"][1:]
    assert np.all(shown <= truth + 1e-12)
    assert np.all(truth - shown < COUNT_RAD)
    assert abs(tr["position"][-1]) > 1000 * COUNT_RAD  # it really turned


@pytest.mark.parametrize("window,step", [(1, 1.534), (10, 0.1534)])
def test_encoder_velocity_is_quantised_to_a_count_per_window(quiet_rig, open_loop, window, step):
    rig = quiet_rig(velocity_source="encoder", velocity_window=window)
    tr = simulate(open_loop(3.0, rig, initial_velocity_rad_s=1.52 * 3.0), duration_s=2.0)
    quantum = COUNT_RAD / (window * DT)
    assert quantum == pytest.approx(step, rel=1e-3)
    v = tr["velocity"][window:]  # the first samples use the shorter window they have
    np.testing.assert_allclose(v / quantum, np.round(v / quantum), rtol=0, atol=1e-6)
    # Between one and two levels are used around the true speed of 4.56 rad/s …
    levels = np.unique(np.round(v[500:] / quantum))
    assert 1 <= len(levels) <= 2
    # … and the differences telescope: their mean is the true mean speed to a count.
    truth = np.mean(tr["omega"][window:])
    assert np.mean(v) == pytest.approx(truth, abs=2 * COUNT_RAD / (len(v) * DT))


# --- tachometer ----------------------------------------------------------------

@pytest.mark.parametrize("tau_tach", [0.005, 0.007, 0.010])
def test_tach_lags_the_shaft_by_its_time_constant(quiet_rig, open_loop, tau_tach):
    rig = quiet_rig(velocity_source="tach", tach=TachParams(time_constant_s=tau_tach, noise_rad_per_s=0.0))
    tr = simulate(open_loop(3.0, rig), duration_s=0.3)
    t_end = tr["t"] + DT
    # Early on the speed is almost a ramp, which a first-order lag delays by its time constant.
    for level in (0.3, 0.5, 0.7):
        delay = np.interp(level, tr["velocity"], tr["t"]) - np.interp(level, tr["omega"], t_end)
        assert delay == pytest.approx(tau_tach, abs=DT)
    # Sample by sample it is the exact discrete lag of the shaft speed.
    p = math.exp(-DT / tau_tach)
    np.testing.assert_allclose(tr["velocity"][1:], p * tr["velocity"][:-1] + (1 - p) * tr["omega"][:-1],
                               rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("sigma", [0.01, 0.05])
def test_tach_ripple_has_the_stated_sigma(quiet_rig, open_loop, sigma):
    n = 5000
    noisy = simulate(open_loop(3.0, quiet_rig(velocity_source="tach", tach=TachParams(noise_rad_per_s=sigma))),
                     duration_s=n * DT, seed=4)
    clean = simulate(open_loop(3.0, quiet_rig(velocity_source="tach")), duration_s=n * DT, seed=4)
    ripple = noisy["velocity"] - clean["velocity"]
    # Open loop, so the noise cannot reach the shaft; its sample std is within 3/√(2n) of σ.
    np.testing.assert_array_equal(noisy["omega"], clean["omega"])
    assert np.std(ripple) == pytest.approx(sigma, rel=3 / math.sqrt(2 * n))
    assert abs(np.mean(ripple)) < 4 * sigma / math.sqrt(n)


# --- DAQ ------------------------------------------------------------------------

def test_twelve_bit_dac_steps_are_4_88_millivolts_and_clip_at_the_range():
    lsb = DaqParams().lsb_v(10.0)
    assert lsb == pytest.approx(4.88e-3, abs=5e-6)
    x = np.linspace(-9.99, 9.99, 2001)
    q = np.array([quantise(v, 10.0, 12, True) for v in x])
    np.testing.assert_allclose(q / lsb, np.round(q / lsb), atol=1e-9)
    assert np.max(np.abs(q - x)) <= lsb / 2 + 1e-12
    # Two's complement: one code short of +10 V at the top, exactly −10 V at the bottom.
    assert quantise(12.0, 10.0, 12, True) == pytest.approx(10.0 - lsb)
    assert quantise(-12.0, 10.0, 12, True) == -10.0
    assert quantise(math.pi, 10.0, 12, False) == math.pi
    assert math.isnan(quantise(math.nan, 10.0, 12, True))  # not a full-scale −10 V


@pytest.mark.parametrize("range_v", INPUT_RANGES_V)
def test_each_input_range_has_its_own_lsb(range_v):
    lsb = 2 * range_v / 4096
    assert DaqParams().lsb_v(range_v) == pytest.approx(lsb)
    x = np.linspace(-0.99 * range_v, 0.99 * range_v, 513)
    q = np.array([quantise(v, range_v, 12, True) for v in x])
    assert np.max(np.abs(q - x)) <= lsb / 2 * (1 + 1e-9)
    assert len(np.unique(q)) == len(x)  # every point a code of its own
    assert quantise(2 * range_v, range_v, 12, True) == pytest.approx(range_v - lsb)


def test_control_column_is_the_dac_output(quiet_rig, open_loop):
    on = simulate(open_loop(math.pi, quiet_rig(daq=DaqParams())), duration_s=0.05)
    off = simulate(open_loop(math.pi, quiet_rig(daq=DaqParams(enabled=False))), duration_s=0.05)
    lsb = DaqParams().lsb_v(10.0)
    assert np.all(on["control"] == round(math.pi / lsb) * lsb)
    assert np.all(off["control"] == math.pi)  # converters off pass the value exactly


def test_a_smaller_tach_range_gives_finer_steps_and_clips_sooner(quiet_rig, open_loop):
    gain = TachParams().gain_v_per_rad_s
    for range_v in (10.0, 2.5):
        rig = quiet_rig(velocity_source="tach", daq=DaqParams(tach_range_v=range_v))
        tr = simulate(open_loop(5.0, rig), duration_s=6.0)
        step = 2 * range_v / 4096 / gain
        v = tr["velocity"]
        np.testing.assert_allclose(v / step, np.round(v / step), atol=1e-6)
        top = (range_v - 2 * range_v / 4096) / gain  # the highest code, in rad/s
        if top < 1.52 * 5.0:
            assert v.max() == pytest.approx(top)  # 7.6 rad/s is 3.8 V: it does not fit in ±2.5 V
            assert tr["omega"][-1] > v.max() + 2
        else:
            assert v.max() < top


# --- timing ---------------------------------------------------------------------

@pytest.mark.parametrize("dt", [1e-3, 1e-2])
def test_sample_period_sets_the_discrete_loop(quiet_rig, discrete_pid_loop, dt):
    pid = PIDParams()
    setpoint = 0.5  # small enough that nothing saturates
    config = SessionConfig(rig=quiet_rig(sample_period_s=dt), controller=ControllerSpec(kind="pid", pid=pid),
                           reference=Waveform.constant(setpoint))
    tr = simulate(config, duration_s=3.0)
    np.testing.assert_allclose(np.diff(tr["t"]), dt, rtol=1e-9)
    k = np.arange(len(tr["t"]))
    y, u = ct.forced_response(discrete_pid_loop(dt, pid), k * dt, np.full(len(k), setpoint)).outputs
    np.testing.assert_allclose(tr["velocity"], y, atol=1e-9)
    np.testing.assert_allclose(tr["control"], u, atol=1e-8)


def test_too_coarse_a_period_destabilises_the_same_gains(quiet_rig, discrete_pid_loop):
    # The filtered derivative's gain per sample, Kd·N/(1 + N·dt), outruns the
    # plant's ZOH pole somewhere between 15 and 20 ms.
    assert np.max(np.abs(ct.poles(discrete_pid_loop(1.5e-2, PIDParams())))) < 1.0
    poles = ct.poles(discrete_pid_loop(2e-2, PIDParams()))
    worst = poles[np.argmax(np.abs(poles))]
    assert abs(worst) > 1.0 and worst.real < 0  # grows, flipping sign every sample
    config = SessionConfig(rig=quiet_rig(sample_period_s=2e-2), controller=ControllerSpec(kind="pid"),
                           reference=Waveform.constant(0.5))
    tail = simulate(config, duration_s=10.0).window(8.0, 10.0)
    u = tail["control"]
    # … until the rails stop it: a Nyquist-rate limit cycle of nearly full swing.
    assert np.all(np.sign(u[1:]) == -np.sign(u[:-1]))
    assert np.min(np.abs(u)) > 9.0


def test_computation_delay_holds_the_command_one_more_sample(quiet_rig, open_loop):
    command = Waveform.sum_of_sines([(2.0, 7.0, 0.3), (1.0, 23.0, 0.0)], offset=1.0)
    now = simulate(open_loop(command, quiet_rig(computation_delay=False)), duration_s=1.0)
    late = simulate(open_loop(command, quiet_rig(computation_delay=True)), duration_s=1.0)
    assert late["control"][0] == 0.0
    np.testing.assert_array_equal(late["control"][1:], now["control"][:-1])
    # The plant starts at rest and is time-invariant: its whole response moves one sample.
    np.testing.assert_allclose(late["omega"][1:], now["omega"][:-1], rtol=0, atol=1e-12)


# --- noise ----------------------------------------------------------------------

def test_seeded_noise_is_reproducible_and_seed_dependent(open_loop):
    rig = FractionalRigParams()  # all sensors real
    a = simulate(open_loop(3.0, rig), duration_s=0.5, seed=11)
    b = simulate(open_loop(3.0, rig), duration_s=0.5, seed=11)
    c = simulate(open_loop(3.0, rig), duration_s=0.5, seed=12)
    for name in ("velocity", "loadcell_force"):
        np.testing.assert_array_equal(a[name], b[name])
        assert not np.array_equal(a[name], c[name])


def test_a_sessions_noise_does_not_depend_on_its_batch_mates(open_loop):
    mine = open_loop(3.0, FractionalRigParams())
    others = [open_loop(v, replace(FractionalRigParams(), tach=TachParams(noise_rad_per_s=0.05))) for v in (1, 2, 4, 5)]
    batch = FractionalBatch([*others[:2], mine, *others[2:]], np.random.default_rng(5))
    alone = FractionalBatch([mine], np.random.default_rng(0))
    alone.rng_state[:] = batch.rng_state[2]  # give it the state it had in the batch
    together = batch.run(0.5)[2]
    solo = alone.run(0.5)[0]
    for name in together.names:
        np.testing.assert_array_equal(together[name], solo[name])
