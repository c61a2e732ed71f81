"""One period of an exactly discretised linear block (zero-order hold).

Both rigs keep their linear part as the first four states and its
transition matrices, packed row-major, in the session's parameter row.
"""

from ._jit import kernel


@kernel
def zoh_step4(p, a, b, x, u0, u1):
    """x[0:4] ← A x[0:4] + B [u0, u1]; A (4×4) starts at p[a], B (4×2) at p[b]."""
    x0, x1, x2, x3 = x[0], x[1], x[2], x[3]
    for r in range(4):
        j = a + 4 * r
        x[r] = (p[j] * x0 + p[j + 1] * x1 + p[j + 2] * x2 + p[j + 3] * x3
                + p[b + 2 * r] * u0 + p[b + 2 * r + 1] * u1)
