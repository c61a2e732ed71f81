"""docs/lab-sheets.md: the lab sheet format, as the model declares it (generated, never edited by hand).

Every key comes from :data:`labs.schema.SHEET` and its sub-models, every rule from their rule
functions' docstrings, every metric and truth from the registries (:mod:`labs.metrics`, filled by
the built-in labs' graders). ``dynolab lab-sheets > docs/lab-sheets.md`` writes it; a test checks
the file is what this prints, so the reference cannot drift from the reader.
"""

from __future__ import annotations

import inspect
import textwrap
from typing import Any

from . import metrics as MX
from .schema import FEEDBACK_MEANINGS, SHEET
from .schema_types import Key, Model, OneKey, Type

EXAMPLE = textwrap.dedent("""\
    ---
    id: motor_speed
    title: Your motor, and a speed loop for it
    version: 1
    rig: fractional
    seed: 17
    fixes:
      rig.sample_period_s: 0.001
      controller.kind: pid
    randomise:
      rig.motor.gain_rad_s_per_v: {relative: 0.1}
    tasks:
      - id: gain
        title: Your motor's gain K
        points: 4
        attempts: 3
        feedback: score_only
        submit:
          answer:
            K: {type: number, unit: (rad/s)/V, label: Motor gain K}
        checks:
          - {name: K, metric: answer, args: {field: K}, target: {truth: motor_gain}, tolerance: 3%, points: 4}
      - id: speed_step
        title: A speed step without much overshoot
        points: 6
        submit:
          setup: {allowed: [controller.pid]}
        run:
          duration_s: 2.0
          base: {controller.loop: velocity, reference.kind: step, reference.amplitude: 5.0, reference.start_s: 0.2}
          scenarios:
            - {name: the 5 rad/s step, seed: 1}
            - {name: under a brake load, hidden: true, seed: 2, changes: {load.profile.offset: 1.0}}
          plot: {signal: velocity}
        checks:
          - {name: overshoot, metric: overshoot_pct, args: {signal: velocity, start_s: 0.2}, at_most: 10, points: 3}
          - {name: settling, metric: settling_time_s, args: {signal: velocity, start_s: 0.2}, at_most: 0.8,
             points: 3}
    ---
    # Your motor, and a speed loop for it

    The Markdown below the front matter is what the student reads.
    """)


def _anchor(model: Model) -> str:
    return model.name.replace(" ", "-")


def _type(t: Type) -> str:
    text = t.text
    for m in t.models():
        text = text.replace(f"mapping: {m.name}", f"mapping: [{m.name}](#{_anchor(m)})")
    return text


def _default(k: Key) -> str:
    if k.required:
        return "required"
    if k.default_text:
        return k.default_text
    d = k.default
    if d is None:
        return "none"
    if isinstance(d, bool):
        return "true" if d else "false"
    if isinstance(d, str):
        return f"`{d}`" if d else '`""`'
    if isinstance(d, int | float):
        return f"{d:g}"
    return f"`{d!r}`".replace("'", "")


def _models(root: Model) -> list[Model]:
    """Every model below ``root`` (itself first), each once, in the order a sheet nests them."""
    out: list[Model] = []

    def visit(m: Model) -> None:
        if m in out:
            return
        out.append(m)
        for k in m.keys:
            for sub in k.type.models():
                visit(sub)

    visit(root)
    return out


def _first_paragraph(obj: Any) -> str:
    """The first paragraph of ``obj``'s docstring on one line, fit for a table cell (| escaped)."""
    doc = inspect.getdoc(obj) or ""
    return " ".join(doc.split("\n\n")[0].split()).replace("``", "`").replace("|", "\\|")


def model_section(m: Model) -> list[str]:
    lines = [f"### {m.name}", "", m.doc, "", "| key | type | default | meaning |", "| --- | --- | --- | --- |"]
    lines += [f"| `{k.name}` | {_type(k.type)} | {_default(k)} | {k.doc} |" for k in m.keys]
    for k in m.keys:
        if isinstance(k.type, OneKey):
            lines += ["", f"`{k.name}` is one of:", ""]
            lines += [f"- `{{{form}: …}}` — {v.doc} ({_type(v.type)})" for form, v in k.type.variants.items()]
    if m.rules:
        lines += ["", "Rules across these keys:", ""]
        lines += [f"- {_first_paragraph(rule)} (`{rule.__name__}`)" for rule in m.rules]
    return lines + [""]


def _signature(fn: Any) -> str:
    params = list(inspect.signature(fn).parameters.values())[1:]  # the first is the Context
    return ", ".join(f"`{p.name}`" if p.default is inspect.Parameter.empty else f"`{p.name}={p.default!r}`"
                     for p in params)


def metric_table() -> list[str]:
    lines = ["| metric | measures | unit | definition; its args |", "| --- | --- | --- | --- |"]
    for name in sorted(MX.METRICS):
        m = MX.METRICS[name]
        secret = " The value is the answer's distance from the truth: never shown to the student." if m.distance \
            else ""
        args = f" Args: {_signature(m.fn)}." if _signature(m.fn) else ""
        definition = _first_paragraph(m.fn) or f"{m.label}."
        lines.append(f"| `{name}` | {m.needs} | {m.unit or '—'} | {definition}{secret}{args} |")
    return lines


def truth_table() -> list[str]:
    lines = ["| truth | the student knows it | definition |", "| --- | --- | --- |"]
    for name in sorted(MX.TRUTHS):
        fn = MX.TRUTHS[name]
        known = "yes" if name in MX.PUBLIC_TRUTHS else "no: a check against it shows its verdict only"
        lines.append(f"| `{name}` | {known} | {_first_paragraph(fn) or '—'} |")
    return lines


def markdown() -> str:
    lines = ["# Lab sheets", "",
             "Generated from the sheet model (`labs/schema.py`) and the registries of metrics and truths "
             "(`labs/metrics.py`, the built-in labs' `graders.py`) by `dynolab lab-sheets`; do not edit.", "",
             "A lab sheet is Markdown with YAML front matter between two `---` lines: the front matter says what "
             "the lab fixes, what each student's variant draws and what is graded; the Markdown is what the "
             "student reads. `dynolab lab validate FILE` (or Validate on the instructor page) lists every "
             "problem of a sheet with its line and field. Setting paths, units and valid ranges are the rig's "
             "([settings.md](./settings.md)); a sheet never restates them.", "",
             "## A worked example", "", "```markdown", EXAMPLE.rstrip(), "```", "",
             "## Keys", "",
             "A key left out, or null, takes its default. A key a mapping does not declare is an error.", ""]
    for m in _models(SHEET):
        lines += model_section(m)
    lines += ["## Feedback modes", "", "| `feedback` | the student reads |", "| --- | --- |"]
    lines += [f"| `{mode}` | {meaning} |" for mode, meaning in FEEDBACK_MEANINGS.items()]
    lines += ["", "## Metrics", "",
              "What a check can measure. `measures`: a run (setup and code tasks), an answer, a recording, or any. "
              "Args are the keywords a check's `args` may give; those without a default it must.", ""]
    lines += metric_table()
    lines += ["", "## Truths", "",
              "What a check's `target: {truth: NAME}` (or a metric's `truth` argument) compares with: a value "
              "of the student's variant.", ""]
    lines += truth_table()
    return "\n".join(lines)
