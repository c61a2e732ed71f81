"""The one place that decides how sim's kernels are compiled."""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numba
from numba import njit


def _source_digest() -> str:
    """Hash of every sim source file.

    numba's on-disk cache only notices edits to the file that holds the
    cached function, not to the functions it inlines from other modules; a
    cache directory per source digest makes any edit recompile.
    """
    h = hashlib.sha1()
    root = Path(__file__).resolve().parent
    for path in sorted(root.rglob("*.py")):
        h.update(str(path.relative_to(root)).encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


_cache_root = Path(os.environ.get("DYNOLAB_NUMBA_CACHE", Path.home() / ".cache" / "dynolab" / "numba"))
numba.config.CACHE_DIR = str(_cache_root / _source_digest())  # type: ignore[attr-defined]

# cache=True keeps the compiled kernels on disk, so a test run or a CLI call
# pays the LLVM compile time once per machine, not once per process.
kernel = njit(cache=True, fastmath=False, nogil=True)

__all__ = ["kernel"]
