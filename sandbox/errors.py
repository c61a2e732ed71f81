"""Who is at fault when a student's controller cannot run.

- :class:`SandboxUnavailable` — this machine cannot sandbox (no bubblewrap,
  not root, the sandbox failed to start): ours to fix; student code is then
  refused, never run unsandboxed.
- :class:`ControllerFault` — the student's code failed: a syntax error, an
  exception, a timeout, a non-finite or non-numeric output, the CPU budget
  spent. ``kind`` says which; ``message`` is the sentence shown to the
  student, ``line`` the line of their code at fault, ``traceback`` their own
  frames only, ``output`` what their code printed (size-capped).
"""

from __future__ import annotations

from typing import Literal

FaultKind = Literal["syntax", "exception", "interface", "bad_output", "non_finite", "timeout", "cpu", "crashed",
                    "protocol", "too_large"]
#: Faults found before the first control period: the code never ran a step (a format error: no attempt spent).
BEFORE_RUNNING: frozenset[str] = frozenset({"syntax", "interface", "too_large"})


class SandboxUnavailable(RuntimeError):
    """Student code cannot be run safely here; ``reason`` says why (shown to the instructor and the student)."""

    def __init__(self, reason: str):
        super().__init__(f"student code cannot run on this server: {reason}")
        self.reason = reason


class SandboxBusy(SandboxUnavailable):
    """Every one of the ``slots`` sandbox slots stayed in use for the wait allowed (a subclass: a caller that
    only knows :class:`SandboxUnavailable` still refuses the code, as before)."""

    def __init__(self, slots: int, waited_s: float):
        super().__init__(f"all {slots} sandbox slots stayed busy for {waited_s:g} s")
        self.slots, self.waited_s = slots, waited_s


class ControllerFault(Exception):
    """The student's controller failed; everything here is theirs to read."""

    def __init__(self, kind: FaultKind, message: str, line: int | None = None,
                 traceback: list[str] | None = None, output: str = ""):
        super().__init__(message)
        self.kind: FaultKind = kind
        self.message = message
        self.line = line
        self.traceback = list(traceback or [])
        self.output = output

    @property
    def before_running(self) -> bool:
        return self.kind in BEFORE_RUNNING

    def report(self) -> str:
        """The message, the student's own traceback lines and their output, as one readable text."""
        parts = [self.message]
        if self.traceback:
            parts.append("Traceback (your code only):\n" + "\n".join(self.traceback))
        if self.output:
            parts.append("Your code printed:\n" + self.output)
        return "\n\n".join(parts)
