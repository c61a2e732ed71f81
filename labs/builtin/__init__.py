"""The six built-in labs: one folder each, a ``sheet.md`` and its ``graders.py``.

Importing this package registers every built-in lab's metrics and truths
(:mod:`labs.metrics`), so their sheets — and any uploaded sheet — may name
them. ``reference.py`` in each folder holds the instructor's solution, which
the tests grade on several variants.
"""

from __future__ import annotations

import importlib
from functools import cache
from pathlib import Path

from ..reader import load_sheet
from ..sheet import LabSheet

HERE = Path(__file__).resolve().parent
LABS = ("pid_tuning", "loadcell_calibration", "sampling", "nonlinear", "load_emulation", "system_id")


def module_name(lab_id: str) -> str:
    return lab_id


for _lab in LABS:
    if (HERE / module_name(_lab) / "graders.py").exists():
        importlib.import_module(f"{__name__}.{module_name(_lab)}.graders")


def sheet_path(lab_id: str) -> Path:
    return HERE / module_name(lab_id) / "sheet.md"


@cache
def builtin_sheet(lab_id: str) -> LabSheet:
    """The built-in lab ``lab_id``, loaded once."""
    if lab_id not in LABS:
        raise KeyError(lab_id)
    return load_sheet(sheet_path(lab_id))


def builtin_sheets() -> list[LabSheet]:
    return [builtin_sheet(lab) for lab in LABS if sheet_path(lab).exists()]
