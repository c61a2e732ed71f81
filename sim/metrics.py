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


def ring_frequency_hz(t: np.ndarray, x: np.ndarray, min_cycles: float = 3.0) -> float:
    """The frequency (Hz) of the strongest ringing in ``x(t)``: its spectral peak, refined by a damped-sine fit.

    Zero crossings count noise once the ring has decayed into it (12–50 % high over a third of a second of
    a tap). Here the ring is first found in time — from the largest 5 ms RMS of the signal less its 20 ms
    moving average, until that RMS falls to twice the window's noise floor — and only that stretch is
    analysed: a Hann window on it, zero-padded, a parabola through the log-magnitude's top three bins.
    Then ``c + d e^(−λt) + e^(−σt)(a cos ωt + b sin ωt)`` (the settling load, the decaying ring) is fitted
    to the whole window from the ring's largest swing, and its ω kept if it lands within two bins of the
    peak. Frequencies below ``min_cycles`` per analysed stretch are not ringing. NaN: too few samples.
    """
    if len(t) < 16:
        return float("nan")
    dt = float(np.median(np.diff(t)))
    hp = x - _moving_average(x, max(1, int(round(0.02 / dt))))
    rms_5ms = np.sqrt(_moving_average(hp ** 2, max(1, int(round(0.005 / dt)))))
    i_ring = int(np.argmax(rms_5ms))
    floor = float(np.percentile(rms_5ms, 20))
    quiet = np.nonzero(rms_5ms[i_ring:] < 2 * floor)[0]
    end = i_ring + (int(quiet[0]) if len(quiet) else len(x) - i_ring)
    lo_i = max(0, i_ring - int(round(0.005 / dt)))
    end = min(len(x), max(end, lo_i + 16))
    seg_t, seg = t[lo_i:end], x[lo_i:end]
    n = len(seg)
    y = seg - np.polyval(np.polyfit(seg_t - seg_t[0], seg, 1), seg_t - seg_t[0])
    n_fft = 1 << int(np.ceil(np.log2(max(16 * n, 4096))))
    spec = np.abs(np.fft.rfft(y * np.hanning(n), n_fft))
    freqs = np.fft.rfftfreq(n_fft, dt)
    lo = max(1, int(np.searchsorted(freqs, min_cycles / (n * dt))))
    if lo >= len(spec) - 2:
        return float("nan")
    k = lo + int(np.argmax(spec[lo:-1]))
    a, b, c = np.log(spec[k - 1:k + 2] + 1e-300)
    shift = 0.5 * (a - c) / (a - 2 * b + c) if a - 2 * b + c < 0 else 0.0
    f_peak = float(freqs[k] + shift * (freqs[1] - freqs[0]))
    bin_hz = 1.0 / (n * dt)
    # Seeds across the peak's bin: a short stretch's peak can sit a bin off, and the fit's cost picks.
    fits = [f for f in (_damped_sine_fit_hz(t, x, f_peak + k * bin_hz / 2) for k in (-1, 0, 1)) if f is not None]
    near = [f for f in fits if abs(f[0] - f_peak) < 2 * bin_hz]
    return min(near, key=lambda f: f[1])[0] if near else f_peak


def _moving_average(x: np.ndarray, n: int) -> np.ndarray:
    """Centred, the ends held (not zero-padded: a window's edges are not a step)."""
    from scipy.ndimage import uniform_filter1d

    return uniform_filter1d(x, n, mode="nearest")


def _damped_sine_fit_hz(t: np.ndarray, x: np.ndarray, f0: float) -> tuple[float, float] | None:
    """(frequency, cost) of the damped-sine fit seeded at ``f0``; None if it cannot be made."""
    from scipy.optimize import least_squares

    dt = float(np.median(np.diff(t)))
    period = max(2, int(round(1.0 / (f0 * dt))))
    if len(x) < 3 * period or f0 <= 0:
        return None
    # The ring alone (a one-period moving average nulls it), so its largest swing marks where the free ring
    # starts; what follows is c + a slow settling (the coil's lag, e^(−λt)) + the decaying sine.
    ring = x - _moving_average(x, period)
    inner = slice(period // 2, max(period // 2 + 1, len(x) // 2))
    i0 = period // 2 + int(np.argmax(np.abs(ring[inner])))
    tt, xx = t[i0:] - t[i0], x[i0:]

    def resid(p: np.ndarray) -> np.ndarray:
        c, d, lam, a, b, sigma, w = p
        return c + d * np.exp(-lam * tt) + np.exp(-sigma * tt) * (a * np.cos(w * tt) + b * np.sin(w * tt)) - xx

    def jac(p: np.ndarray) -> np.ndarray:
        # Exact, so the solver evaluates the model once a step instead of eight times (finite differences).
        c, d, lam, a, b, sigma, w = p
        slow, env, cos, sin = np.exp(-lam * tt), np.exp(-sigma * tt), np.cos(w * tt), np.sin(w * tt)
        ring = env * (a * cos + b * sin)
        return np.column_stack([np.ones_like(tt), slow, -tt * d * slow, env * cos, env * sin, -tt * ring,
                                tt * env * (b * cos - a * sin)])

    w0 = 2 * np.pi * f0
    p0 = np.array([float(np.mean(xx[len(xx) // 2:])), 0.0, 50.0, float(ring[i0]), 0.0, 0.3 * f0, w0])
    # Decay rates and the frequency bounded: a rate past 1/dt or a frequency far off the peak is no ring's.
    inf, top = np.inf, 1.0 / dt
    bounds = ([-inf, -inf, 0.0, -inf, -inf, 0.0, 0.5 * w0], [inf, inf, top, inf, inf, top, 1.5 * w0])
    try:
        fit = least_squares(resid, p0, jac=jac, x_scale="jac", max_nfev=400, bounds=bounds)
    except (ValueError, np.linalg.LinAlgError):
        return None
    return (float(fit.x[6] / (2 * np.pi)), float(fit.cost)) if fit.success and fit.x[6] > 0 else None
