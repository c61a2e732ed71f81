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
def uniform(states, i):
    """SplitMix64 step for session ``i``: a float in (0, 1)."""
    s = states[i] + _GOLDEN
    states[i] = s
    z = (s ^ (s >> _S30)) * _M1
    z = (z ^ (z >> _S27)) * _M2
    z = z ^ (z >> _S31)
    return ((z >> _S11) + np.uint64(1)) * _TWO_M53 * (1.0 - _TWO_M53)


@kernel
def normal(states, i):
    """Standard normal deviate for session ``i`` (Box–Muller, one of the pair)."""
    u1 = uniform(states, i)
    u2 = uniform(states, i)
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)
