"""Each student's own rig: drawn from a variant source and the student's name, and recorded.

The draw is deterministic (a grade is reproducible, and the bench the
student works on *is* the variant the grader knows) and per parameter: each
randomised path gets its own generator from a 64-bit seed of (student,
path), so adding a parameter to a sheet does not redraw the others.
Drawn numbers keep five significant digits, which is what a student can
read off a bench and what an instructor can check by eye.

Where the seeds come from is the :class:`VariantSource`:

- :class:`KeyedSource` — what the server uses: HMAC-SHA256 under a secret
  key of (course, lab, publication, student, path). Without the key nobody
  can compute a student's variant, and each course offering (publication)
  draws its own.
- :class:`SheetSeed` — the sheet's committed ``seed`` (or any number),
  hashed with SHA-256: for offline work and tests only, since anyone with the
  sheet computes every student's variant from it.
- :class:`GivenVariant` — the values themselves, as an instructor exported
  them (the preview's JSON), to grade one student's work offline as the
  server did.
"""

from __future__ import annotations

import hashlib
import hmac
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sim.errors import SettingError
from sim.rigs import RIGS
from sim.settings import Value, Values

from .errors import GraderError, SubmissionFormatError
from .sheet import LabSheet, Randomise, Spec, Task


class VariantSource:
    """Where a student's draw comes from: a 64-bit seed per (student, path); ``path`` "" is the noise base."""

    def seed(self, sheet: LabSheet, student: str, path: str) -> int:
        raise NotImplementedError

    def values(self, sheet: LabSheet, student: str) -> dict[str, Value] | None:
        """The drawn values if the source holds them (an exported variant); None: draw them from :meth:`seed`."""
        return None

    def spec_values(self, sheet: LabSheet, student: str) -> dict[str, dict[str, float]] | None:
        """Each task's drawn specs if the source holds them; None: draw them from :meth:`seed`."""
        return None

    def describe(self) -> dict[str, Any]:
        """What the grade's provenance says of the source: never a key, never a seed that redraws the variant."""
        raise NotImplementedError


@dataclass(frozen=True)
class SheetSeed(VariantSource):
    """Seeds from SHA-256 of a public number (the sheet's committed seed): offline work and tests only."""

    number: int

    def seed(self, sheet: LabSheet, student: str, path: str) -> int:
        digest = hashlib.sha256(f"{self.number}\x00{student}\x00{path}".encode()).digest()
        return int.from_bytes(digest[:8], "big")

    def describe(self) -> dict[str, Any]:
        return {"kind": "sheet_seed", "seed": self.number}


@dataclass(frozen=True)
class KeyedSource(VariantSource):
    """Seeds from HMAC-SHA256(key, course, lab, publication, student, path): the server's draw.

    ``publication`` names the course offering and its current draw (an id and a salt the instructor may
    renew before the first submission), so two offerings of one lab give one student different variants.
    """

    key: bytes = field(repr=False)
    course: str
    lab: str
    publication: str

    def seed(self, sheet: LabSheet, student: str, path: str) -> int:
        message = "\x00".join((self.course, self.lab, self.publication, student, path)).encode()
        return int.from_bytes(hmac.new(self.key, message, hashlib.sha256).digest()[:8], "big")

    def describe(self) -> dict[str, Any]:
        return {"kind": "keyed", "course": self.course, "publication": self.publication}


@dataclass(frozen=True)
class GivenVariant(VariantSource):
    """A variant as exported (values and the noise seed): grades offline what the server graded."""

    drawn: Mapping[str, Value]
    noise_seed: int = 0
    student: str = ""
    #: Each task's drawn specs, ``{task: {name: value}}`` (the export's ``specs``).
    specs: Mapping[str, Mapping[str, float]] = field(default_factory=dict)

    def seed(self, sheet: LabSheet, student: str, path: str) -> int:
        if path:
            raise GraderError("a given variant has its values, not the seeds they were drawn from")
        return self.noise_seed

    def values(self, sheet: LabSheet, student: str) -> dict[str, Value]:
        if self.student and student != self.student:
            raise SubmissionFormatError("student", f"the variant given is {self.student!r}'s, not {student!r}'s")
        paths = [r.path for r in sheet.randomise]
        missing = [p for p in paths if p not in self.drawn]
        extra = [p for p in self.drawn if p not in paths]
        if missing or extra:
            raise SubmissionFormatError("variant", f"the variant given does not fit {sheet.id}: "
                                        + "; ".join([*(f"{p} missing" for p in missing),
                                                     *(f"{p} is not randomised" for p in extra)]))
        return {p: self.drawn[p] for p in paths}

    def spec_values(self, sheet: LabSheet, student: str) -> dict[str, dict[str, float]]:
        self.values(sheet, student)  # the same student and sheet, or the same error
        out: dict[str, dict[str, float]] = {}
        for task in sheet.tasks:
            given = self.specs.get(task.id, {})
            missing = [s.name for s in task.specs if s.name not in given]
            if missing:
                raise SubmissionFormatError("specs", f"the variant given has no {', '.join(missing)} for task "
                                                     f"{task.id}")
            out[task.id] = {s.name: float(given[s.name]) for s in task.specs}
        return out

    def describe(self) -> dict[str, Any]:
        return {"kind": "given"}


def offline_source(sheet: LabSheet) -> SheetSeed:
    """The sheet's committed seed: what the library uses when no source is given (offline work, tests)."""
    return SheetSeed(sheet.seed)


def variant_seed(sheet: LabSheet, student: str, path: str = "", source: VariantSource | None = None) -> int:
    """The 64-bit seed of ``student``'s draw of ``path`` (empty: the student's scenario noise base)."""
    return (source or offline_source(sheet)).seed(sheet, student, path)


def _draw(r: Randomise, rng: np.random.Generator, integer: bool) -> Value:
    if r.kind == "choices":
        return r.choices[int(rng.integers(len(r.choices)))]
    if integer:
        return int(rng.integers(int(np.ceil(r.low)), int(np.floor(r.high)) + 1))
    x = float(rng.uniform(r.low, r.high))
    rounded = float(f"{x:.5g}")
    return rounded if r.low <= rounded <= r.high else x


def draw_variant(sheet: LabSheet, student: str, source: VariantSource | None = None) -> dict[str, Value]:
    """``{path: value}`` of every randomised parameter for ``student`` (``source`` None: the sheet's seed)."""
    if not isinstance(student, str) or not student:
        raise SubmissionFormatError("student", "a variant needs the student's name")
    source = source or offline_source(sheet)
    given = source.values(sheet, student)
    if given is not None:
        return given
    settings = RIGS[sheet.rig].settings
    out: dict[str, Value] = {}
    for r in sheet.randomise:
        rng = np.random.default_rng(source.seed(sheet, student, r.path))
        out[r.path] = _draw(r, rng, settings[r.path].kind == "int")
    return out


def spec_path(task: str, name: str) -> str:
    """The seed path of a task's spec: never a setting's path, so a spec and a parameter never share a draw."""
    return f"spec/{task}/{name}"


def _draw_spec(spec: Spec, rng: np.random.Generator) -> float:
    if spec.choices:
        return float(spec.choices[int(rng.integers(len(spec.choices)))])
    x = float(rng.uniform(spec.low, spec.high))
    rounded = float(f"{x:.{spec.digits}g}")
    return rounded if spec.low <= rounded <= spec.high else x


def draw_specs(sheet: LabSheet, student: str, source: VariantSource | None = None) -> dict[str, dict[str, float]]:
    """``{task: {name: value}}`` of every task's specs for ``student`` (tasks without specs: ``{}``).

    Drawn from the same source as the variant (the server's key), rounded to the spec's digits: the
    student reads them on their task, and a classmate's differ.
    """
    if not isinstance(student, str) or not student:
        raise SubmissionFormatError("student", "a variant needs the student's name")
    source = source or offline_source(sheet)
    given = source.spec_values(sheet, student)
    if given is not None:
        return given
    return {task.id: {s.name: _draw_spec(s, np.random.default_rng(source.seed(sheet, student,
                                                                            spec_path(task.id, s.name))))
                      for s in task.specs} for task in sheet.tasks}


def task_specs(sheet: LabSheet, task: Task, student: str, source: VariantSource | None = None) -> dict[str, float]:
    """``task``'s specs as ``student`` drew them."""
    return draw_specs(sheet, student, source)[task.id]


def variant_setup(sheet: LabSheet, student: str, source: VariantSource | None = None) -> Values:
    """Defaults + the sheet's fixes + the student's drawn values, validated: the student's bench."""
    changes = {**sheet.fixed, **draw_variant(sheet, student, source)}
    try:
        return RIGS[sheet.rig].settings.validate(changes)
    except SettingError as exc:
        # The sheet validated its ranges one by one; a combination that fails is the sheet's (ours).
        raise GraderError(f"variant of {student!r} for {sheet.id} is not a valid setup: {exc}") from exc
