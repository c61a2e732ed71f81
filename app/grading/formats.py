"""Is a submission well formed? Asked at the POST, so a malformed one is a 422 and spends no attempt.

labs' facade has ``grade`` (which parses first) but no parse-only call; this
reaches the same parsers, which is what grading will run, so the POST and
the worker can never disagree about what is malformed. (Asked of labs: a
``labs.check_format(sheet, task_id, student, answer, recording)``.)
"""

from __future__ import annotations

from typing import Any

import labs
import sandbox
from labs.submissions import parse_answer, parse_code, parse_setup, parse_window


def check_format(sheet: labs.LabSheet, task: labs.Task, student: str, answer: Any,
                 recording: labs.Recording | None, source: labs.VariantSource) -> None:
    """Raise :class:`labs.SubmissionFormatError` (field at fault) unless ``answer`` can be graded, and
    :class:`sandbox.SandboxUnavailable` for code this server cannot run safely (it never runs it otherwise).

    ``source``: the server's keyed draw, the one the worker grades on."""
    variant = labs.variant_setup(sheet, student, source)
    if task.kind == "answer":
        parse_answer(task, answer)
    elif task.kind == "setup":
        parse_setup(sheet, task, answer, variant)
    elif task.kind == "code":
        parse_code(task, answer)
        sandbox.probe()
    else:
        parse_window(sheet, task, answer, recording, variant)
