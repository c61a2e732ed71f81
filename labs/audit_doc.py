"""The audit as people read it: a plain-text table (``dynolab lab audit``), Markdown, and docs/lab-audit.md.

docs/lab-audit.md is the audit table of every built-in task: ``python -m labs.audit_doc [--variants N]
[--run-variants M] > docs/lab-audit.md``. The page says which sizes and which code it was measured with,
so a table is never mistaken for another run's.
"""

from __future__ import annotations

import argparse

from .audit import SheetAudit, audit_sheet
from .builtin import builtin_sheets
from .provenance import code_version

INTRO = """# The lab audit of the built-in labs

`dynolab lab audit sheet.md [--variants N] [--run-variants M] [--json]` measures, for every task of a
sheet, on N made-up students' variants:

- **guess** — a blind guesser's chance of full marks within the attempts allowed. Answer tasks: the
  best values to try, learnt from one set of N variants' truths (per field when each check's verdict is
  told, whole answers when only an undecodable score or nothing is told), their cover of a second set's
  truths, and in brackets the share of N simulated guessers on a third set who played that strategy
  through the grader and read only what a student is shown. Setup and code tasks: the bench's defaults
  and textbook PID gains (a controller that outputs 0 V for code), graded. Recording tasks: a window of
  the student's own idle bench.
- **copy** — the chance that student i's correct (reference) answer gets full marks on student i+1's
  variant.
- **reference** — the share of variants on which the reference answer gets full marks.
- **honest** — the share on which a simulated honest student (the lab's `honest.py`: a bench-like run
  with the rig's noise and quantisation, a standard method) gets full marks; "no honest model" where
  the lab has none yet.

Thresholds (the sheet's `audit:`, a task's own overriding): guess ≤ 5 %, copy ≤ 5 %, reference 100 %,
honest ≥ 99 %. `dynolab lab validate` warns past them (answer and recording tasks, N = 20). The
instructor's page shows the same table (`GET /api/v1/labs/{id}/audit`, answer and recording tasks).

An uploaded sheet has no reference or honest student: its guess and copy figures come from the truths
(the exactly right answer of one variant submitted on another), and the table says what it cannot
compute. A built-in lab's honest student is `labs/builtin/<lab>/honest.py`:

```python
def honest(task_id: str, bench: Values, rng: numpy.random.Generator,
           specs: Mapping[str, float] | None = None) -> tuple[answer, Recording | None]
```

where `bench` is the student's variant setup (`labs.variant_setup(sheet, student)`) and `specs` the
task's specification as that student reads it (passed only for a task with `specs:`); it runs the rig
on it (noise from `rng`, the bench's quantisation) and measures as the sheet says, and raises `KeyError`
for a task it does not model. `labs/builtin/system_id/honest.py` is the pattern.

These figures are the "after" of issue 16: the built-in labs as retuned to meet the thresholds (the
"past thresholds" column names what some still miss).
"""


def table(audit: SheetAudit) -> str:
    """The audit as a plain-text table, one row a task, then every warning."""
    head = ("task", "kind", "feedback", "tries", "guess", "copy", "reference", "honest", "N")
    rows = [head]
    for t in audit.tasks:
        rows.append((t.task, t.kind, t.feedback, str(t.attempts or "∞"), t.guess.text(), t.copy.text(),
                     t.reference.text(), t.honest.text() if t.honest.rate is not None else t.honest.note,
                     str(t.reference.n or t.guess.n)))
    widths = [max(len(r[i]) for r in rows) for i in range(len(head))]
    lines = [f"{audit.lab} — audit on {audit.variants} variants ({audit.run_variants} for tasks that run the rig)"]
    lines += ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip() for r in rows]
    warnings = audit.warnings()
    lines += ["", *(f"warning: {w}" for w in warnings)] if warnings else ["", "within every threshold"]
    return "\n".join(lines)


def markdown(audit: SheetAudit) -> str:
    """The audit as a Markdown table (docs/lab-audit.md), with the figures past their thresholds named."""
    lines = [f"### {audit.lab}", "", f"Sheet `{audit.sha256[:12]}` (sha-256 of its text).", "",
             "| task | kind | feedback | attempts | guess | copy | reference | honest | N | "
             "past thresholds |", "|---|---|---|---|---|---|---|---|---|---|"]
    for t in audit.tasks:
        honest = t.honest.text() if t.honest.rate is not None else t.honest.note
        lines.append(f"| {t.task} | {t.kind} | {t.feedback} | {t.attempts or '∞'} | {t.guess.text()} | "
                     f"{t.copy.text()} | {t.reference.text()} | {honest} | {t.reference.n or t.guess.n} | "
                     f"{', '.join(t.past()) or 'none'} |")
    return "\n".join(lines) + "\n"


def document(variants: int, run_variants: int) -> str:
    parts = [INTRO, f"Measured at N = {variants} for answer and recording tasks and N = {run_variants} for setup "
             f"and code tasks (they run the rig per variant and guess), code version `{code_version()}`.\n"]
    for sheet in builtin_sheets():
        parts.append(markdown(audit_sheet(sheet, variants=variants, run_variants=run_variants)))
    return "\n".join(parts)


def main() -> None:
    parser = argparse.ArgumentParser(description="Print docs/lab-audit.md")
    parser.add_argument("--variants", type=int, default=100)
    parser.add_argument("--run-variants", type=int, default=20)
    args = parser.parse_args()
    print(document(args.variants, args.run_variants), end="")


if __name__ == "__main__":
    main()
