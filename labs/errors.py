"""Who is at fault when a lab cannot be read or a submission cannot be graded.

Three kinds, kept apart because they cost the student differently:

- :class:`SheetError` — the lab sheet itself is wrong (the instructor's to
  fix); it carries every :class:`SheetIssue` found, each with file, line and
  field, so one upload shows them all.
- :class:`SubmissionFormatError` — the student's submission is malformed
  (a missing field, a setting out of range, a recording from another setup):
  not graded, no attempt spent; ``field`` names the part at fault.
- :class:`GraderError` — our bug: the submission was well formed and the
  grader failed anyway. The student is told it is ours.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class SheetIssue:
    """One thing wrong with a sheet, printed as ``FILE:LINE: field: message``."""

    file: str
    line: int
    field: str
    message: str

    def __str__(self) -> str:
        return f"{self.file}:{self.line}: {self.field}: {self.message}"


class SheetError(ValueError):
    """A sheet that cannot be used; ``issues`` lists every problem found, in line order."""

    def __init__(self, issues: list[SheetIssue]):
        self.issues = sorted(issues, key=lambda i: (i.file, i.line))
        super().__init__("\n".join(str(i) for i in self.issues))


class SubmissionFormatError(ValueError):
    """A malformed submission: not graded, no attempt spent. ``field`` is the dotted path at fault."""

    def __init__(self, field: str, message: str):
        super().__init__(f"{field}: {message}" if field else message)
        self.field = field
        self.message = message


class GraderError(RuntimeError):
    """The grader failed on a well-formed submission: our bug, not the student's."""
