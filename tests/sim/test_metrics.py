"""Figures of merit on signals whose answers are known in closed form."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from sim.metrics import chattering, flat_intervals, lockin, lockin_amplitude, peak, rms, step_info

DT = 1e-3


@pytest.mark.parametrize("tau,target,initial", [(1.01, 6.0, 0.0), (0.2, -2.0, 1.0)])
def test_step_info_of_a_first_order_step(tau, target, initial):
    t = np.arange(0.0, 12.0 * tau, DT)
    y = initial + (target - initial) * (1.0 - np.exp(-t / tau))
    info = step_info(t, y, target, initial)
    assert info.rise_time_s == pytest.approx(tau * math.log(9.0), abs=DT)  # 10 % → 90 %
    assert info.settling_time_s == pytest.approx(tau * math.log(50.0), abs=DT)  # into ±2 %
    assert info.overshoot_pct == 0.0
    assert info.steady_state_error == pytest.approx(0.0, abs=abs(target - initial) * math.exp(-11.0))


def test_step_info_of_an_underdamped_second_order_step():
    zeta, wn = 0.5, 4.0
    wd = wn * math.sqrt(1 - zeta**2)

    def y(t):
        return 1 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * t))

    t = np.arange(0.0, 10.0, DT)
    info = step_info(t, 3.0 * y(t), 3.0)
    assert info.overshoot_pct == pytest.approx(100 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2)), abs=1e-3)
    assert info.peak == pytest.approx(3.0 * (1 + math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2))), rel=1e-6)
    t10 = brentq(lambda s: y(s) - 0.1, 0.0, math.pi / wd)
    t90 = brentq(lambda s: y(s) - 0.9, 0.0, math.pi / wd)
    assert info.rise_time_s == pytest.approx(t90 - t10, abs=DT)
    # Settling: the last time |y − 1| = 2 %, found between the extrema that bracket it.
    extrema = np.pi / wd * np.arange(1, 20)
    last = max(k for k in range(len(extrema)) if abs(y(extrema[k]) - 1) > 0.02)
    t_settle = brentq(lambda s: abs(y(s) - 1) - 0.02, extrema[last], extrema[last] + 0.5 * math.pi / wd)
    assert info.settling_time_s == pytest.approx(t_settle, abs=DT)


def test_step_info_reports_a_step_that_never_settles():
    t = np.arange(0.0, 5.0, DT)
    info = step_info(t, 1.0 + 0.5 * np.sin(3 * t), 1.0, initial=0.0)
    assert math.isnan(info.settling_time_s)
    with pytest.raises(ValueError, match="target"):
        step_info(t, t, 1.0, initial=1.0)


def test_rms_and_peak_of_a_sine():
    t = np.arange(0.0, 10.0, DT)  # ten whole periods of 1 Hz
    x = 2.0 * np.sin(2 * math.pi * t + 0.4)
    assert rms(x) == pytest.approx(2.0 / math.sqrt(2), rel=1e-9)
    # Sampling misses the crest by at most half a sample: A(1 − cos(ω·dt/2)).
    assert peak(x) == pytest.approx(2.0, abs=2.0 * (1 - math.cos(math.pi * DT)))
    assert peak(-3.0 + 0.0 * x) == 3.0
    assert rms(np.full(10, -1.5)) == 1.5


def test_lockin_returns_the_cosine_and_sine_coefficients():
    t = np.arange(0.0, 5 * math.pi, DT * math.pi)  # five whole periods of ω = 2, sampled evenly
    omega = 2.0
    x = 2.5 + 0.3 * np.cos(omega * t) - 1.2 * np.sin(omega * t) + 0.7 * np.sin(3 * omega * t)
    c, s = lockin(t, x, omega)
    assert c == pytest.approx(0.3, abs=1e-12)
    assert s == pytest.approx(-1.2, abs=1e-12)
    assert lockin_amplitude(t, x, omega) == pytest.approx(math.hypot(0.3, 1.2), abs=1e-12)
    # A phase φ in A sin(ωt + φ) comes back as (A sin φ, A cos φ), as AFC's θ does.
    c, s = lockin(t, 2.0 * np.sin(omega * t + 0.6), omega)
    assert (c, s) == pytest.approx((2.0 * math.sin(0.6), 2.0 * math.cos(0.6)), abs=1e-12)


def test_lockin_leakage_off_whole_periods_is_of_order_one_over_periods():
    omega = 2.0
    t = np.arange(0.0, 10.3 * math.pi, 1e-3)  # 5.15 periods
    err = abs(lockin_amplitude(t, np.sin(omega * t), omega) - 1.0)
    assert 1e-4 < err < 1.0 / 5.15


def test_chattering_of_a_synthetic_square():
    t = np.arange(0.0, 2.0, DT)
    f_hz, amp = 50.0, 4.0
    u = amp * np.where((t * f_hz) % 1.0 < 0.5, 1.0, -1.0) + 1.0  # ±4 V about a 1 V offset
    ch = chattering(t, u)
    assert ch.amplitude_p2p == pytest.approx(2 * amp)
    # Every edge reverses the increments' sign: two reversals a period.
    assert ch.switch_rate_hz == pytest.approx(2 * f_hz, rel=0.02)
    quiet = chattering(t, np.full_like(t, 3.0))
    assert quiet.amplitude_p2p == 0.0 and quiet.switch_rate_hz == 0.0
    with pytest.raises(ValueError, match="chattering window"):
        chattering(t[:10], u[:10])


def test_flat_intervals_finds_the_open_gaps():
    t = np.arange(0.0, 1.0, DT)
    x = np.where((t >= 0.2) & (t < 0.25), 0.0, 1.0)
    x = np.where((t >= 0.6) & (t < 0.63), 1e-4, x)
    x[-50:] = 0.0
    found = flat_intervals(t, x, level=0.0, tol=1e-3)
    assert [(round(iv.start_s, 6), round(iv.end_s, 6)) for iv in found] == [(0.2, 0.25), (0.6, 0.63), (0.95, 0.999)]
    assert found[0].length_s == pytest.approx(0.05)
    assert len(flat_intervals(t, x, tol=1e-3, min_length_s=0.04)) == 2
    assert flat_intervals(t, x, tol=1e-5)[1].start_s == pytest.approx(0.95)
