"""The six built-in labs: one folder each, a ``sheet.md`` and its ``graders.py``.

Importing this package registers every built-in lab's metrics and truths
(:mod:`labs.metrics`), so their sheets — and any uploaded sheet — may name
them. ``reference.py`` in each folder holds the instructor's solution, which
the tests grade on several variants.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path

from ..reader import load_sheet
from ..sheet import LabSheet

HERE = Path(__file__).resolve().parent
LABS = ("pid_tuning", "loadcell_calibration", "sampling", "nonlinear", "load_emulation", "system_id")

# Registered by plain imports, as the rigs are (sim.rigs): each lab's metrics and truths (pid_tuning has none
# of its own).
from .load_emulation import graders as _load_emulation  # noqa: E402, F401
from .loadcell_calibration import graders as _loadcell_calibration  # noqa: E402, F401
from .nonlinear import graders as _nonlinear  # noqa: E402, F401
from .sampling import graders as _sampling  # noqa: E402, F401
from .system_id import graders as _system_id  # noqa: E402, F401


def sheet_path(lab_id: str) -> Path:
    return HERE / lab_id / "sheet.md"


@cache
def builtin_sheet(lab_id: str) -> LabSheet:
    """The built-in lab ``lab_id``, loaded once."""
    if lab_id not in LABS:
        raise KeyError(lab_id)
    return load_sheet(sheet_path(lab_id))


def builtin_sheets() -> list[LabSheet]:
    return [builtin_sheet(lab) for lab in LABS if sheet_path(lab).exists()]
