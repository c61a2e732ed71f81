"""The one place that decides how sim's kernels are compiled."""

from numba import njit

# cache=True keeps the compiled kernels on disk, so a test run or a CLI call
# pays the LLVM compile time once per machine, not once per process.
kernel = njit(cache=True, fastmath=False, nogil=True)

__all__ = ["kernel"]
