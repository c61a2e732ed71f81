"""State-periodic adaptive learning control (Ahn, Chen & Moore).

For ``v' = −a(x) sgn v + u`` with ``a`` periodic in the distance travelled
``s = ∫|v|dt``: ``u = â sgn v + v_d' − (α+λ)e_v − αλ e_x`` and
``â(s) = â(s − s_p) − K sgn v (e_v + λ e_x)``; ``â`` is stored against
``s``, not time, so a slower or faster pass still finds last cycle's value.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .._jit import kernel
from ..scalar import sign
from ..settings.declared import Declared
from .layout import (
    C_SP_ALPHA,
    C_SP_GAIN,
    C_SP_LAMBDA,
    C_SP_PERIOD,
    S_AHAT,
    S_DIST,
    S_SP_N,
    S_SP_READ,
    SPALC_PER_PERIOD,
    SPALC_RING,
)


@dataclass(frozen=True)
class SPALCParams(Declared):
    alpha: float = 3.0
    lam: float = 3.0
    gain: float = 3.0
    trajectory_period_rad: float = 8.0 * math.pi


@kernel
def _recall(c, s, mem, target):
    """â stored at distance ``target`` (linear in s), 0 before the first cycle."""
    n = int(s[S_SP_N])
    lo = n - SPALC_RING if n > SPALC_RING else 0
    if n == 0 or target < mem[2 * (lo % SPALC_RING)]:
        return 0.0
    r = int(s[S_SP_READ])
    if r < lo:
        r = lo
    while r + 1 < n and mem[2 * ((r + 1) % SPALC_RING)] <= target:
        r += 1
    s[S_SP_READ] = r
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
    lam, alpha = c[C_SP_LAMBDA], c[C_SP_ALPHA]
    sp = c[C_SP_PERIOD]
    previous = _recall(c, s, mem, distance - sp) if distance >= sp else 0.0
    a_hat = previous - c[C_SP_GAIN] * sign(v) * (e_v + lam * e_x)
    s[S_AHAT] = a_hat
    n = int(s[S_SP_N])
    last = mem[2 * ((n - 1) % SPALC_RING)] if n > 0 else -1.0e300
    if distance - last >= sp / SPALC_PER_PERIOD:
        j = 2 * (n % SPALC_RING)
        mem[j] = distance
        mem[j + 1] = a_hat
        s[S_SP_N] = n + 1
    s[S_DIST] = distance
    return a_hat * sign(v) + ref_accel - (alpha + lam) * e_v - alpha * lam * e_x
