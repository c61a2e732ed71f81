"""Per-session, counter-free pseudo-random numbers for sensor noise.

Each session carries its own 64-bit generator state, seeded from the
injected :class:`numpy.random.Generator`, so a session's noise does not
depend on which other sessions share its batch.
"""

from __future__ import annotations

import math

import numpy as np

from ._jit import kernel

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_S30 = np.uint64(30)
_S27 = np.uint64(27)
_S31 = np.uint64(31)
_S11 = np.uint64(11)
_TWO_M53 = 1.0 / 9007199254740992.0


def seed_states(rng: np.random.Generator, n_sessions: int) -> np.ndarray:
    """Draw one generator state per session from the injected generator."""
    return rng.integers(1, 2**63 - 1, size=n_sessions, dtype=np.int64).astype(np.uint64)


@kernel
def splitmix(state):
    """One SplitMix64 step: ``(next state, a float in (0, 1))``.

    Taking and returning the state, rather than an array slot, lets a caller
    draw ahead and commit the state only for the draws it uses.
    """
    s = state + _GOLDEN
    z = (s ^ (s >> _S30)) * _M1
    z = (z ^ (z >> _S27)) * _M2
    z = z ^ (z >> _S31)
    return s, ((z >> _S11) + np.uint64(1)) * _TWO_M53 * (1.0 - _TWO_M53)


@kernel
def uniform(states, i):
    """SplitMix64 step for session ``i``: a float in (0, 1)."""
    s, u = splitmix(states[i])
    states[i] = s
    return u


@kernel
def normal(states, i):
    """Standard normal deviate for session ``i`` (Box–Muller, one of the pair)."""
    u1 = uniform(states, i)
    u2 = uniform(states, i)
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)


@kernel
def normal_pair(state):
    """Two independent standard normal deviates: ``(next state, z₀, z₁)``.

    Marsaglia and Bray's polar method (numpy's legacy ``gauss`` uses it too):
    a point uniform in the unit disc carries the cosine and sine of a uniform
    angle, so the pair costs one log and one square root and no sincos, the
    dearest part of plain Box–Muller. 21 % of the points are rejected, so the
    number of uniforms a pair draws varies; the stream is still a function
    of the seed alone.
    """
    while True:
        state, u1 = splitmix(state)
        state, u2 = splitmix(state)
        a = 2.0 * u1 - 1.0
        b = 2.0 * u2 - 1.0
        r2 = a * a + b * b
        if 0.0 < r2 < 1.0:
            break
    scale = math.sqrt(-2.0 * math.log(r2) / r2)
    return state, a * scale, b * scale
