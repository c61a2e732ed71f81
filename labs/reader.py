"""Reading a lab sheet file: the front matter split off, parsed with its lines, walked by the model.

:func:`load_sheet` either returns a :class:`~labs.sheet.LabSheet` or raises
:class:`~labs.errors.SheetError` listing *every* problem with its file, line and
field — an instructor fixes a sheet in one pass, not one error per upload. What
is checked is declared in :mod:`labs.schema`.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import yaml

from . import yamlmarks
from .errors import SheetError, SheetIssue
from .schema import SHEET
from .schema_types import Reading, build_model, read_model
from .sheet import AuditThresholds, LabSheet


def split_front_matter(text: str) -> tuple[str, str, int]:
    """(YAML text, Markdown body, line offset of the YAML); raises ValueError without front matter."""
    lines = text.splitlines(keepends=True)
    if not lines or lines[0].strip() != "---":
        raise ValueError("a lab sheet starts with a line '---' and YAML front matter")
    for i in range(1, len(lines)):
        if lines[i].strip() == "---":
            return "".join(lines[1:i]), "".join(lines[i + 1:]), 1
    raise ValueError("the front matter has no closing '---' line")


def parse_sheet(text: str, file: str = "<sheet>") -> LabSheet:
    """The sheet in ``text`` (named ``file`` in its errors); :class:`SheetError` with every issue."""
    try:
        front, body, offset = split_front_matter(text)
    except ValueError as exc:
        raise SheetError([SheetIssue(file, 1, "front matter", str(exc))]) from None
    try:
        doc = yamlmarks.load(front, offset)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = mark.line + 1 + offset if mark is not None else 1
        problem = getattr(exc, "problem", None) or str(exc)
        raise SheetError([SheetIssue(file, line, "front matter", f"not valid YAML: {problem}")]) from None
    r = Reading(doc, file)
    if not isinstance(doc.value, dict):
        r.issue("", "the front matter must be a mapping of fields")
        raise SheetError(r.issues)
    values = read_model(r, SHEET, doc.value, "", into=r.top)
    if r.issues:
        raise SheetError(r.issues)
    fields = build_model(SHEET, values)
    return LabSheet(**{**fields, "audit": fields["audit"] or AuditThresholds()}, body=body, file=file,
                    sha256=hashlib.sha256(text.encode()).hexdigest())


def load_sheet(path: str | Path) -> LabSheet:
    """The sheet at ``path``; :class:`SheetError` (file, line, field each) if anything is wrong."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise SheetError([SheetIssue(str(p), 1, "file", f"cannot read: {exc}")]) from None
    return parse_sheet(text, str(p))


def validate_sheet(path: str | Path) -> list[SheetIssue]:
    """Every issue of the sheet at ``path`` (empty if it is good)."""
    try:
        load_sheet(path)
    except SheetError as exc:
        return exc.issues
    return []
