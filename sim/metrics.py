"""Figures of merit computed from traces: plain functions of arrays."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class StepInfo:
    rise_time_s: float
    overshoot_pct: float
    settling_time_s: float
    steady_state_error: float
    peak: float


def step_info(t: np.ndarray, y: np.ndarray, target: float, initial: float = 0.0, settle_band: float = 0.02,
              tail_s: float | None = None) -> StepInfo:
    """Rise (10→90 %), overshoot, settling into ±band of the step, final error.

    The final value is the mean of the last ``tail_s`` (default: last 5 %).
    """
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    span = target - initial
    if span == 0:
        raise ValueError("step_info needs target ≠ initial")
    frac = (y - initial) / span
    tail = t >= (t[-1] - (tail_s if tail_s is not None else 0.05 * (t[-1] - t[0])))
    final = float(np.mean(y[tail]))
    above10 = np.nonzero(frac >= 0.1)[0]
    above90 = np.nonzero(frac >= 0.9)[0]
    rise = float(t[above90[0]] - t[above10[0]]) if len(above10) and len(above90) else float("nan")
    peak_frac = float(np.max(frac))
    overshoot = max(0.0, (peak_frac - 1.0) * 100.0)
    outside = np.nonzero(np.abs(y - target) > settle_band * abs(span))[0]
    if len(outside) == 0:
        settling = 0.0
    elif outside[-1] == len(t) - 1:
        settling = float("nan")
    else:
        settling = float(t[outside[-1] + 1] - t[0])
    return StepInfo(rise, overshoot, settling, float(target - final), float(initial + peak_frac * span))


def rms(x: np.ndarray) -> float:
    x = np.asarray(x, float)
    return float(np.sqrt(np.mean(x * x)))


def peak(x: np.ndarray) -> float:
    return float(np.max(np.abs(np.asarray(x, float))))


def lockin(t: np.ndarray, x: np.ndarray, omega_rad_s: float) -> tuple[float, float]:
    """Fourier coefficients ``(c, s)`` of x at ω: ``x ≈ c cos ωt + s sin ωt``.

    Exact for a window of whole periods; otherwise leakage is of order
    1/(number of periods).
    """
    t = np.asarray(t, float)
    x = np.asarray(x, float)
    return (float(2 * np.mean(x * np.cos(omega_rad_s * t))), float(2 * np.mean(x * np.sin(omega_rad_s * t))))


def lockin_amplitude(t: np.ndarray, x: np.ndarray, omega_rad_s: float) -> float:
    c, s = lockin(t, x, omega_rad_s)
    return float(np.hypot(c, s))


@dataclass(frozen=True)
class Chattering:
    amplitude_p2p: float  # median peak-to-peak of the switching component
    switch_rate_hz: float  # sign changes of the control's increments per second


def chattering(t: np.ndarray, u: np.ndarray, window_s: float = 0.05) -> Chattering:
    """Switching amplitude and rate of a control signal.

    The amplitude is the median over windows of ``window_s`` of max − min of
    u; the window is short, so a slow continuous part adds only its slope
    times the window.
    """
    t = np.asarray(t, float)
    u = np.asarray(u, float)
    dt = float(np.median(np.diff(t)))
    n = max(2, int(round(window_s / dt)))
    m = len(u) // n
    if m == 0:
        raise ValueError("trace shorter than one chattering window")
    blocks = u[: m * n].reshape(m, n)
    p2p = float(np.median(blocks.max(axis=1) - blocks.min(axis=1)))
    du = np.diff(u)
    du = du[du != 0]
    flips = int(np.count_nonzero(np.diff(np.sign(du)) != 0)) if len(du) > 1 else 0
    return Chattering(p2p, flips / float(t[-1] - t[0]))


@dataclass(frozen=True)
class Interval:
    start_s: float
    end_s: float

    @property
    def length_s(self) -> float:
        return self.end_s - self.start_s


def flat_intervals(t: np.ndarray, x: np.ndarray, level: float = 0.0, tol: float = 0.0,
                   min_length_s: float = 0.0) -> list[Interval]:
    """Maximal runs where ``|x − level| ≤ tol`` (the backlash's open gap)."""
    t = np.asarray(t, float)
    inside = np.abs(np.asarray(x, float) - level) <= tol
    edges = np.diff(inside.astype(np.int8))
    starts = [int(i) for i in np.nonzero(edges == 1)[0] + 1]
    ends = [int(i) for i in np.nonzero(edges == -1)[0] + 1]
    if inside[0]:
        starts.insert(0, 0)
    if inside[-1]:
        ends.append(len(t))
    out = []
    for a, b in zip(starts, ends):
        end_t = t[b] if b < len(t) else t[-1]
        iv = Interval(float(t[a]), float(end_t))
        if iv.length_s >= min_length_s:
            out.append(iv)
    return out
