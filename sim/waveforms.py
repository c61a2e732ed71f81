"""Time-dependent signals: references and load profiles.

A waveform is described in Python by :class:`Waveform` and packed into one
row of floats, which the compiled kernels evaluate with :func:`evaluate`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ._jit import kernel
from .errors import SettingError

KINDS = ("constant", "step", "sine", "square", "ramp", "chirp", "table")
K_CONSTANT, K_STEP, K_SINE, K_SQUARE, K_RAMP, K_CHIRP, K_TABLE = range(len(KINDS))

MAX_SINES = 4
MAX_TABLE = 32

W_KIND = 0
W_OFFSET = 1
W_LEVEL = 2  # step: value after the step; square: high level
W_START = 3  # step time, ramp start, chirp start
W_PERIOD = 4
W_DUTY = 5
W_SLOPE = 6
W_W0 = 7
W_W1 = 8
W_DURATION = 9
W_NSIN = 10
W_SIN = 11  # (amplitude, omega, phase) × MAX_SINES
W_NTAB = W_SIN + 3 * MAX_SINES
W_TAB_T = W_NTAB + 1
W_TAB_V = W_TAB_T + MAX_TABLE
WAVE_LEN = W_TAB_V + MAX_TABLE


@dataclass(frozen=True)
class Waveform:
    """A signal of time. Build with the class methods; units are the caller's.

    ``sine`` is ``offset + Σ aₖ sin(ωₖ t + φₖ)`` (ω in rad/s); ``square`` is
    ``offset`` then ``level`` for the first ``duty`` of each ``period_s``.
    """

    kind: str = "constant"
    offset: float = 0.0
    level: float = 0.0
    start_s: float = 0.0
    period_s: float = 1.0
    duty: float = 0.5
    slope: float = 0.0
    omega0_rad_s: float = 0.0
    omega1_rad_s: float = 0.0
    duration_s: float = 1.0
    sines: tuple[tuple[float, float, float], ...] = ()
    table: tuple[tuple[float, float], ...] = field(default=())

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise SettingError("kind", f"waveform kind must be one of {', '.join(KINDS)}, got {self.kind!r}")
        if self.kind == "square" and not (self.period_s > 0 and 0 < self.duty < 1):
            raise SettingError("period_s" if self.period_s <= 0 else "duty",
                               "square waveform needs period_s > 0 and 0 < duty < 1")
        if self.kind == "chirp" and self.duration_s <= 0:
            raise SettingError("duration_s", "chirp waveform needs duration_s > 0")
        if len(self.sines) > MAX_SINES:
            raise SettingError("sines", f"at most {MAX_SINES} sine components")
        if self.kind == "table":
            if not 1 <= len(self.table) <= MAX_TABLE:
                raise SettingError("points", f"table waveform needs 1..{MAX_TABLE} points")
            times = [p[0] for p in self.table]
            # Equal times are a jump: value() never interpolates across a zero-length interval.
            if any(b < a for a, b in zip(times, times[1:])):
                raise SettingError("points", "table times must not decrease")

    @classmethod
    def constant(cls, value: float) -> Waveform:
        return cls("constant", offset=value)

    @classmethod
    def step(cls, value: float, at_s: float = 0.0, initial: float = 0.0) -> Waveform:
        return cls("step", offset=initial, level=value, start_s=at_s)

    @classmethod
    def sine(cls, amplitude: float, omega_rad_s: float, offset: float = 0.0, phase_rad: float = 0.0) -> Waveform:
        return cls("sine", offset=offset, sines=((amplitude, omega_rad_s, phase_rad),))

    @classmethod
    def sum_of_sines(cls, components: list[tuple[float, float, float]], offset: float = 0.0) -> Waveform:
        return cls("sine", offset=offset, sines=tuple((float(a), float(w), float(p)) for a, w, p in components))

    @classmethod
    def square(cls, low: float, high: float, period_s: float, duty: float = 0.5) -> Waveform:
        return cls("square", offset=low, level=high, period_s=period_s, duty=duty)

    @classmethod
    def ramp(cls, slope: float, offset: float = 0.0, start_s: float = 0.0) -> Waveform:
        return cls("ramp", offset=offset, slope=slope, start_s=start_s)

    @classmethod
    def chirp(cls, amplitude: float, omega0_rad_s: float, omega1_rad_s: float, duration_s: float,
              offset: float = 0.0) -> Waveform:
        return cls("chirp", offset=offset, level=amplitude, omega0_rad_s=omega0_rad_s,
                   omega1_rad_s=omega1_rad_s, duration_s=duration_s)

    @classmethod
    def from_table(cls, points: list[tuple[float, float]]) -> Waveform:
        return cls("table", table=tuple((float(t), float(v)) for t, v in points))

    def pack(self) -> np.ndarray:
        row = np.zeros(WAVE_LEN)
        row[W_KIND] = KINDS.index(self.kind)
        row[W_OFFSET] = self.offset
        row[W_LEVEL] = self.level
        row[W_START] = self.start_s
        row[W_PERIOD] = self.period_s
        row[W_DUTY] = self.duty
        row[W_SLOPE] = self.slope
        row[W_W0] = self.omega0_rad_s
        row[W_W1] = self.omega1_rad_s
        row[W_DURATION] = self.duration_s
        row[W_NSIN] = len(self.sines)
        for k, (a, w, p) in enumerate(self.sines):
            row[W_SIN + 3 * k: W_SIN + 3 * k + 3] = (a, w, p)
        row[W_NTAB] = len(self.table)
        for k, (t, v) in enumerate(self.table):
            row[W_TAB_T + k] = t
            row[W_TAB_V + k] = v
        return row

    def __call__(self, t: np.ndarray | float) -> np.ndarray:
        """Evaluate in Python, for tests and for plotting a profile."""
        row = self.pack()
        ts = np.atleast_1d(np.asarray(t, dtype=float))
        return np.array([evaluate(row, float(x)) for x in ts])


@kernel
def evaluate(w, t):
    kind = int(w[W_KIND])
    if kind == K_CONSTANT:
        return w[W_OFFSET]
    if kind == K_STEP:
        return w[W_LEVEL] if t >= w[W_START] else w[W_OFFSET]
    if kind == K_SINE:
        value = w[W_OFFSET]
        for k in range(int(w[W_NSIN])):
            j = W_SIN + 3 * k
            value += w[j] * math.sin(w[j + 1] * t + w[j + 2])
        return value
    if kind == K_SQUARE:
        phase = (t / w[W_PERIOD]) % 1.0
        return w[W_LEVEL] if phase < w[W_DUTY] else w[W_OFFSET]
    if kind == K_RAMP:
        return w[W_OFFSET] + (w[W_SLOPE] * (t - w[W_START]) if t > w[W_START] else 0.0)
    if kind == K_CHIRP:
        # Linear sweep of the instantaneous frequency from ω0 to ω1.
        tau = t - w[W_START]
        if tau < 0.0:
            return w[W_OFFSET]
        if tau > w[W_DURATION]:
            tau = w[W_DURATION]
        rate = (w[W_W1] - w[W_W0]) / w[W_DURATION]
        return w[W_OFFSET] + w[W_LEVEL] * math.sin(w[W_W0] * tau + 0.5 * rate * tau * tau)
    n = int(w[W_NTAB])
    if t <= w[W_TAB_T]:
        return w[W_TAB_V]
    for k in range(1, n):
        t1 = w[W_TAB_T + k]
        if t <= t1:
            t0 = w[W_TAB_T + k - 1]
            v0 = w[W_TAB_V + k - 1]
            return v0 + (w[W_TAB_V + k] - v0) * (t - t0) / (t1 - t0)
    return w[W_TAB_V + n - 1]
