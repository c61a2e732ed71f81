"""Each student's own rig: drawn from the lab's seed and the student's name, and recorded.

The draw is deterministic (a grade is reproducible, and the bench the
student works on *is* the variant the grader knows) and per parameter: each
randomised path gets its own generator from ``sha256(seed, student,
path)``, so adding a parameter to a sheet does not redraw the others.
Drawn numbers keep five significant digits, which is what a student can
read off a bench and what an instructor can check by eye.
"""

from __future__ import annotations

import hashlib

import numpy as np

from sim.errors import SettingError
from sim.rigs import RIGS
from sim.settings.spec import Value, Values

from .errors import GraderError, SubmissionFormatError
from .sheet import LabSheet, Randomise


def variant_seed(sheet: LabSheet, student: str, path: str = "") -> int:
    """The 64-bit seed of ``student``'s draw of ``path`` (empty: the student's scenario noise base)."""
    digest = hashlib.sha256(f"{sheet.seed}\x00{student}\x00{path}".encode()).digest()
    return int.from_bytes(digest[:8], "big")


def _draw(r: Randomise, rng: np.random.Generator, integer: bool) -> Value:
    if r.kind == "choices":
        return r.choices[int(rng.integers(len(r.choices)))]
    if integer:
        return int(rng.integers(int(np.ceil(r.low)), int(np.floor(r.high)) + 1))
    x = float(rng.uniform(r.low, r.high))
    rounded = float(f"{x:.5g}")
    return rounded if r.low <= rounded <= r.high else x


def draw_variant(sheet: LabSheet, student: str) -> dict[str, Value]:
    """``{path: value}`` of every randomised parameter for ``student``."""
    if not isinstance(student, str) or not student:
        raise SubmissionFormatError("student", "a variant needs the student's name")
    settings = RIGS[sheet.rig].settings
    out: dict[str, Value] = {}
    for r in sheet.randomise:
        rng = np.random.default_rng(variant_seed(sheet, student, r.path))
        out[r.path] = _draw(r, rng, settings[r.path].kind == "int")
    return out


def variant_setup(sheet: LabSheet, student: str) -> Values:
    """Defaults + the sheet's fixes + the student's drawn values, validated: the student's bench."""
    changes = {**sheet.fixed, **draw_variant(sheet, student)}
    try:
        return RIGS[sheet.rig].settings.validate(changes)
    except SettingError as exc:
        # The sheet validated its ranges one by one; a combination that fails is the sheet's (ours).
        raise GraderError(f"variant of {student!r} for {sheet.id} is not a valid setup: {exc}") from exc
