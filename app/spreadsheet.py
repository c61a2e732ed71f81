"""CSV cells that no spreadsheet runs as a formula, and the ``#`` lines of a recording's preamble.

A guard on the raw text of a line misses what a spreadsheet sees: it splits
the line as CSV first, so ``a,"=1+1",b`` holds the cell ``=1+1`` although no
comma is followed by ``=``. Every line here is written by the csv module
from its cells, and the guard looks at each cell as a reader will get it.
"""

from __future__ import annotations

import csv
import io
import re
from collections.abc import Iterable

# What a spreadsheet reads as a formula at the start of a cell (OWASP's list, and LF for good measure).
FORMULA_START = ("=", "+", "-", "@", "\t", "\r", "\n")
# A cell of text stays on its line: a quoted newline would end a "#" line mid-cell for a reader that
# skips comment lines before parsing, and the csv module leaves a CR unquoted when the line ends in LF.
_CONTROL = re.compile(r"[\x00-\x1f\x7f\u2028\u2029]")


def safe_cell(text: str) -> str:
    """The text cell as a spreadsheet shows text: control characters as spaces, and a leading ``'``
    where it would start a formula.

    Only for text: a number of ours (``-1.5``) is written as it is.
    """
    text = _CONTROL.sub(" ", text)
    if text.startswith(FORMULA_START):
        return "'" + text
    return text


def row(cells: Iterable[str]) -> str:
    """One CSV line (no terminator) of the cells, each through :func:`safe_cell`."""
    out = io.StringIO()
    csv.writer(out, lineterminator="").writerow([safe_cell(c) for c in cells])
    return out.getvalue()


def preamble_line(label: str, *values: str) -> str:
    """A ``# label,value,...`` line: a CSV row whose first cell starts with ``#``.

    The label is ours and must need no quoting, or the line would begin with a
    quote and no longer read as a comment; the values may hold anything.
    """
    if _CONTROL.search(label) or any(c in label for c in ',"'):
        raise ValueError(f"a preamble label is plain text: {label!r}")
    return row(["# " + label, *values])
