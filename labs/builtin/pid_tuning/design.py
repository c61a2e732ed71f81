"""PID design for pid_tuning as a student does it: a model from K and τ, pole placement on it, and a correction
from what a run of the bench shows.

The model is the identified plant ``K/(τs + 1)`` (times ``1/s`` for the position loop), the tachometer's
datasheet lag, and the rig's PID as its docstring writes it (``u = Kp·e + Ki∫e − Kd·N·s/(s + N)·y``, the
derivative on the measurement). Its closed-loop step is a ratio of polynomials, evaluated exactly on the
control period's grid (:func:`step_response`); the speed loop's PI puts a zero at ``−Ki/Kp`` that the
textbook second-order formulas ignore, so the gains for an overshoot and a rise time are solved for on the
model (:func:`solve_gains`), starting from those formulas. What the model leaves out — the DAC's ±10 V
during a fast step, the DAC's and the tachometer's quantisation, the noise's lift of a peak — the run on the
bench shows, and :func:`corrected_targets` moves the model's targets by what the bench missed: a student's
"aim a little higher next time".

The reference (:mod:`.reference`) and the honest student (:mod:`.honest`) both design with this; the
reference from the true K and τ, the student from their own identification.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sim import metrics as M

DT_S = 0.001


@dataclass(frozen=True)
class Plant:
    """What the student knows of their motor: K and τ (measured), the tachometer's lag (datasheet)."""

    gain: float
    tau_s: float
    tach_lag_s: float = 0.007
    position: bool = False


@dataclass(frozen=True)
class Gains:
    kp: float
    ki: float = 0.0
    kd: float = 0.0
    n: float = 100.0

    def setup(self, with_kd: bool = True) -> dict[str, object]:
        """The setup answer (``with_kd=False``: where the task sets Kd itself)."""
        pid = {"kp": round(self.kp, 6), "ki": round(self.ki, 6), "kd": round(self.kd, 6),
               "derivative_filter_rad_s": round(self.n, 6)}
        if not with_kd:
            del pid["kd"]
        return {"setup": {"controller": {"pid": pid}}}


def _loop(plant: Plant, g: Gains) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(numerator from the reference, numerator from a load, common denominator) of the measured signal.

    ``y = H·P·(u − d)`` with ``H`` the tachometer's lag (1 for the encoder's angle), ``u = C·e − D·y``,
    ``C = Kp + Ki/s`` and ``D = Kd·N·s/(s + N)``: ``y/r = H P C/(1 + H P (C + D))``.
    """
    n_p = np.array([plant.gain])
    d_p = np.polymul([plant.tau_s, 1.0], [1.0, 0.0]) if plant.position else np.array([plant.tau_s, 1.0])
    if not plant.position:
        d_p = np.polymul(d_p, [plant.tach_lag_s, 1.0])
    n_c, d_c = (np.array([g.kp, g.ki]), np.array([1.0, 0.0])) if g.ki else (np.array([g.kp]), np.array([1.0]))
    n_d, d_d = np.array([g.kd * g.n, 0.0]), np.array([1.0, g.n])
    mul = np.convolve
    num_r = mul(mul(n_p, n_c), d_d)
    num_l = -mul(mul(n_p, d_c), d_d)
    den = _add(_add(mul(mul(d_p, d_c), d_d), mul(mul(n_p, n_c), d_d)), mul(mul(n_p, n_d), d_c))
    return num_r, num_l, den


def _add(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The sum of two polynomials (coefficients highest power first)."""
    out = np.zeros(max(len(a), len(b)))
    out[len(out) - len(a):] += a
    out[len(out) - len(b):] += b
    return out


def step_response(plant: Plant, g: Gains, duration_s: float, load: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """(t, y) of the model's measured output after a unit step of the reference (or of the load)."""
    num_r, num_l, den = _loop(plant, g)
    num = num_l if load else num_r
    t = np.arange(0.0, duration_s, DT_S)
    # Partial fractions of N(s)/(s·D(s)) (the poles distinct, as a design's are): the DC gain N(0)/D(0)
    # plus Σ N(p)/(p·D'(p))·e^(p·t).
    poles = np.roots(den)
    c = np.polyval(num, poles) / (poles * np.polyval(np.polyder(den), poles))
    y = np.polyval(num, 0.0) / np.polyval(den, 0.0) + (np.exp(np.outer(t, poles)) @ c).real
    return t, y


def stable(plant: Plant, g: Gains) -> bool:
    return bool(np.all(np.roots(_loop(plant, g)[2]).real < 0))


def step_metrics(t: np.ndarray, y: np.ndarray, target: float = 1.0) -> tuple[float, float]:
    """(overshoot %, 10–90 % rise time s), as the grader's metrics define them (for a run of the bench)."""
    info = M.step_info(t, y, target)
    return info.overshoot_pct, info.rise_time_s


def _crossing(t: np.ndarray, y: np.ndarray, level: float) -> float:
    i = int(np.argmax(y >= level))
    if y[i] < level:
        return math.nan
    if i == 0:
        return float(t[0])
    return float(t[i - 1] + (level - y[i - 1]) / (y[i] - y[i - 1]) * (t[i] - t[i - 1]))


def model_metrics(t: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """(overshoot %, 10–90 % rise time s) of a model's unit step, the crossings interpolated between samples:
    smooth in the gains, which Newton's method needs (the bench's are whole periods)."""
    return max(0.0, (float(np.max(y)) - 1.0) * 100.0), _crossing(t, y, 0.9) - _crossing(t, y, 0.1)


def textbook(plant: Plant, overshoot_pct: float, rise_s: float, kd: float = 0.0) -> Gains:
    """Pole placement from the second-order formulas: ζ from the overshoot, ωn from the rise time.

    ``os = exp(−πζ/√(1 − ζ²))`` and ``t_r·ωn ≈ 1 − 0.4167ζ + 2.917ζ²`` (10–90 %). The speed loop's
    characteristic polynomial is ``(τ + K·Kd)s² + (1 + K·Kp)s + K·Ki``, the position loop's (PD)
    ``τs² + (1 + K·Kd)s + K·Kp``.
    """
    lg = math.log(max(overshoot_pct, 0.5) / 100.0)
    zeta = -lg / math.sqrt(math.pi**2 + lg**2)
    wn = (1.0 - 0.4167 * zeta + 2.917 * zeta**2) / rise_s
    k, tau = plant.gain, plant.tau_s
    if plant.position:
        return Gains(kp=wn**2 * tau / k, kd=max((2 * zeta * wn * tau - 1.0) / k, 0.01))
    lead = tau + k * kd
    return Gains(kp=max((2 * zeta * wn * lead - 1.0) / k, 0.1), ki=wn**2 * lead / k, kd=kd)


def _with(g: Gains, x: np.ndarray, position: bool) -> Gains:
    """The gains with the two solved for (log Kp, log Kd) or (log Kp, log Ki) set from ``x``."""
    if position:
        return Gains(kp=float(np.exp(x[0])), kd=float(np.exp(x[1])), n=g.n)
    return Gains(kp=float(np.exp(x[0])), ki=float(np.exp(x[1])), kd=g.kd, n=g.n)


def solve_gains(plant: Plant, overshoot_pct: float, rise_s: float, start: Gains, iterations: int = 20) -> Gains:
    """The two gains (Kp, Ki; Kp, Kd for the position loop) whose model step has this overshoot and rise.

    Newton's method on (log gain, log gain), its Jacobian by finite differences, each step halved until the
    model stays stable and the miss shrinks.
    """
    duration_s = 6.0 * rise_s  # past the peak of any response with this rise

    def miss(x: np.ndarray) -> np.ndarray:
        g = _with(start, x, plant.position)
        if not stable(plant, g):
            return np.array([1e3, 1e3])
        os_, tr = model_metrics(*step_response(plant, g, duration_s))
        if not math.isfinite(tr):
            return np.array([1e3, 1e3])
        return np.array([(os_ - overshoot_pct) / 10.0, math.log(tr / rise_s)])

    x = np.log([start.kp, start.kd if plant.position else start.ki])
    f = miss(x)
    for _ in range(iterations):
        if abs(f[0]) < 0.005 and abs(f[1]) < 0.002:  # 0.05 points, 0.2 %
            break
        h = 0.02
        jac = np.column_stack([(miss(x + h * e) - f) / h for e in np.eye(2)])
        try:
            dx = -np.linalg.solve(jac, f)
        except np.linalg.LinAlgError:
            break
        dx = np.clip(dx, -1.0, 1.0)
        for _ in range(8):
            trial = miss(x + dx)
            if np.abs(trial).sum() < np.abs(f).sum():
                x, f = x + dx, trial
                break
            dx = dx / 2.0
        else:
            break
    return _with(start, x, plant.position)


def corrected_targets(spec: tuple[float, float], aimed: tuple[float, float],
                      measured: tuple[float, float]) -> tuple[float, float]:
    """The model's next (overshoot, rise) targets: the last ones moved by what the bench missed the spec by."""
    (os_spec, tr_spec), (os_aim, tr_aim), (os_b, tr_b) = spec, aimed, measured
    return max(os_aim + (os_spec - os_b), 0.2), tr_aim * tr_spec / tr_b


def dip_of(plant: Plant, g: Gains, load_v: float, duration_s: float = 2.5) -> float:
    """The model's largest speed dip after a load step of ``load_v`` (motor-volt equivalents)."""
    _, y = step_response(plant, g, duration_s, load=True)
    return float(np.max(np.abs(y))) * load_v


def kp_for_dip(plant: Plant, ki: float, dip: float, load_v: float) -> float:
    """The Kp whose model dip under the load step is ``dip`` (the dip falls as Kp grows): bisection in log Kp."""
    lo, hi = math.log(0.05), math.log(100.0)
    for _ in range(40):
        mid = (lo + hi) / 2.0
        if dip_of(plant, Gains(kp=math.exp(mid), ki=ki), load_v) > dip:
            lo = mid
        else:
            hi = mid
    return math.exp(hi)
