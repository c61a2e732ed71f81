"""State-periodic adaptive learning control (Ahn, Chen & Moore).

For ``v' = −a(x) sgn v + u`` with ``a`` periodic in the distance travelled
``s = ∫|v|dt``: ``u = â sgn v + v_d' − (α+λ)e_v − αλ e_x`` and
``â(s) = â(s − s_p) − K sgn v (e_v + λ e_x)``; ``â`` is stored against
``s``, not time, so a slower or faster pass still finds last cycle's value.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._jit import kernel
from ..scalar import sign
from ..settings.declared import Declared
from .row import PARAMETERS, STATE, pack_fields

#: Pairs (distance, â) SPALC keeps; it appends only when s has grown by
#: s_p / SPALC_PER_PERIOD, so the ring spans a period whatever the speed.
SPALC_PER_PERIOD = 4096
SPALC_RING = 2 * SPALC_PER_PERIOD


@dataclass(frozen=True)
class SPALCParams(Declared):
    alpha: float = 3.0
    lam: float = 3.0
    gain: float = 3.0
    trajectory_period_rad: float = 8.0 * math.pi

    def memory_len(self, dt_s: float) -> int:
        return 2 * SPALC_RING

    def pack(self, row: np.ndarray, dt_s: float) -> None:
        pack_fields(row, SPALC, self)


SPALC = PARAMETERS.claim("spalc", SPALCParams)
SPALC_STATE = STATE.claim("spalc", ("a_hat", "distance", "theta_prev", "stored", "read"))


@kernel
def _recall(c, s, mem, target):
    """â stored at distance ``target`` (linear in s), 0 before the first cycle."""
    n = int(s[SPALC_STATE.stored])
    lo = n - SPALC_RING if n > SPALC_RING else 0
    if n == 0 or target < mem[2 * (lo % SPALC_RING)]:
        return 0.0
    r = int(s[SPALC_STATE.read])
    if r < lo:
        r = lo
    while r + 1 < n and mem[2 * ((r + 1) % SPALC_RING)] <= target:
        r += 1
    s[SPALC_STATE.read] = r
    j = 2 * (r % SPALC_RING)
    if r + 1 >= n:
        return mem[j + 1]
    j1 = 2 * ((r + 1) % SPALC_RING)
    s0, s1 = mem[j], mem[j1]
    if s1 <= s0:
        return mem[j + 1]
    return mem[j + 1] + (mem[j1 + 1] - mem[j + 1]) * (target - s0) / (s1 - s0)


@kernel
def spalc_step(c, s, mem, e_x, e_v, v, ref_accel, distance):
    """Acceleration command; ``e = measured − desired``."""
    lam, alpha = c[SPALC.lam], c[SPALC.alpha]
    sp = c[SPALC.trajectory_period_rad]
    previous = _recall(c, s, mem, distance - sp) if distance >= sp else 0.0
    a_hat = previous - c[SPALC.gain] * sign(v) * (e_v + lam * e_x)
    s[SPALC_STATE.a_hat] = a_hat
    n = int(s[SPALC_STATE.stored])
    last = mem[2 * ((n - 1) % SPALC_RING)] if n > 0 else -1.0e300
    if distance - last >= sp / SPALC_PER_PERIOD:
        j = 2 * (n % SPALC_RING)
        mem[j] = distance
        mem[j + 1] = a_hat
        s[SPALC_STATE.stored] = n + 1
    s[SPALC_STATE.distance] = distance
    return a_hat * sign(v) + ref_accel - (alpha + lam) * e_v - alpha * lam * e_x
