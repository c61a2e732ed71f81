"""The tap test: a window from the tap to the recording's end reads the housing's ring, not the noise it
decays into — version 1's zero crossings read a 0.35 s window 12–50 % high, while the student's own
frequency answer from the same data passed."""

from __future__ import annotations

import numpy as np
import pytest

import labs
from labs.builtin.loadcell_calibration import reference as R
from sim import metrics as M

SHEET = labs.builtin_sheet("loadcell_calibration")


@pytest.mark.parametrize("window", [(0.02, 0.37), (0.0, 0.2)])
def test_a_window_from_the_tap_passes_on_noisy_recordings_of_many_variants(window):
    for i in range(6):
        name = f"tapper-{i}"
        rec = R.tap_recording(labs.variant_setup(SHEET, name), quiet=False)
        start, end = window
        tap = labs.grade(SHEET, "tap", name, {"window": {"start_s": start, "end_s": end}}, rec)
        assert tap.score == 1.0, (name, tap.checks[0].feedback)
        # The student's frequency from the same samples, by the same fit, passes the answer task too.
        t, f = rec.samples[:, 0], rec.samples[:, rec.columns.index("loadcell_force")]
        keep = (t >= start) & (t < end)
        answer = labs.grade(SHEET, "natural_frequency", name, {"frequency_hz": M.ring_frequency_hz(t[keep], f[keep])})
        assert answer.score == 1.0, (name, answer.checks[0].feedback)


def test_the_ring_frequency_of_a_clean_damped_sine_is_its_frequency():
    """An oracle: a damped sine at 123.4 Hz (ζ = 0.05) on a settling offset, sampled at 10 kHz."""
    t = np.arange(0, 0.3, 1e-4)
    wn = 2 * np.pi * 123.4 / np.sqrt(1 - 0.05 ** 2)
    x = 2.0 - 0.5 * np.exp(-t / 0.02) + np.exp(-0.05 * wn * t) * np.cos(2 * np.pi * 123.4 * t)
    assert M.ring_frequency_hz(t, x) == pytest.approx(123.4, rel=1e-3)
