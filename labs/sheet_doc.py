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
from .checks import judge
from .reader import parse_sheet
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
          - {name: K, metric: answer, args: {field: K}, target: {truth: motor_gain}, tolerance: 3%,
             points: 4}
      - id: speed_step
        title: A speed step with your own overshoot
        points: 6
        specs:
          overshoot: {range: [5, 15], unit: "%", label: Overshoot, digits: 2}
        submit:
          setup: {allowed: [controller.pid]}
        run:
          duration_s: 2.0
          base: {controller.loop: velocity, reference.kind: step, reference.amplitude: 5.0,
                 reference.start_s: 0.2}
          scenarios:
            - {name: the 5 rad/s step, seed: 1}
            - {name: under a brake load, hidden: true, seed: 2,
               changes: {load.profile.offset: 1.0}}
          plot: {signal: velocity}
        checks:
          - {name: overshoot, metric: overshoot_pct, args: {signal: velocity, start_s: 0.2},
             target: {spec: overshoot}, tolerance: 1.5, points: 3}
          - {name: settling, metric: settling_time_s, args: {signal: velocity, start_s: 0.2},
             at_most: 0.8, points: 3}
    ---
    # Your motor, and a speed loop for it

    The Markdown below the front matter is what the student reads.
    """)


#: The example, piece by piece: what each part of a sheet is for, in the order a sheet grades.
WALKTHROUGH = [
    ("The variant", "`fixes` are settings every student's rig has and cannot change (here a 1 ms control period "
     "and a PID controller). `randomise` draws each student's own value of a setting, their variant, which "
     "the server draws once per student and keeps (here their motor's gain, within ±10 % of the rig's): "
     "that is what they measure. The sheet's `seed` draws the variants of offline grading and tests."),
    ("Tasks and what is submitted", "A task is what the student submits once per attempt and what it is worth. "
     "`submit` says what that is: `answer` fields (numbers they measured), a `setup` of the settings they may "
     "change (`allowed`), a `recording` of their own rig, or `code`. `gain` asks for one number, K; "
     "`speed_step` for the gains of the speed loop."),
    ("Checks", "A check measures one number with a metric and compares it in exactly one way: `at_most`, "
     "`at_least`, a `band`, or a `target` with a `tolerance` (a number, or a percentage like `3%`). Its "
     "`points` are given if it passes; a task's checks add up to its `points`. The student reads a sentence "
     "with the number in it, such as {overshoot_sentence} (a check's `feedback` may word it otherwise)."),
    ("Metrics", "What a check measures, from the [table below](#metrics): `answer` reads an answer field "
     "(`args: {field: K}`); `overshoot_pct` and `settling_time_s` read a run's trace (`args: {signal: velocity, "
     "start_s: 0.2}`: the column and when the step starts). A check's `args` are its metric's keywords; Validate "
     "names one that is missing or unknown."),
    ("Truths", "A check's `target: {truth: NAME}` compares with the student's own variant, not a number on the "
     "sheet: `motor_gain` is their randomised `rig.motor.gain_rad_s_per_v`, so K passes within 3 % of *their* "
     "motor's gain. The [truths](#truths) are the values a check can compare with; the student never reads one "
     "that they are meant to measure."),
    ("Scenarios", "A setup or code task is graded by running the submission: `run` gives the length, the "
     "`base` settings every run starts from (over the fixes and the student's setup), and one or more "
     "`scenarios`, each a run with its own noise `seed` and `changes`. The student runs the visible one; a "
     "`hidden` one (here a brake load) checks that the gains hold beyond what they tuned on. A check applies "
     "to every scenario unless its `scenarios` names some."),
    ("Specs", "A spec is a number of the task's specification drawn per student and shown on their task (here "
     "`overshoot`, their own overshoot in 5–15 %, kept to 2 digits). A check compares with it by "
     "`{spec: NAME}` in `at_most`, `at_least` or `target` (here `target: {spec: overshoot}`, ± 1.5 points), so "
     "a classmate's gains, tuned for another overshoot, do not pass."),
]


def _overshoot_sentence() -> str:
    """What the grader says of the example's overshoot check when a student whose spec is 9.5 % gets 12.1 %."""
    check = parse_sheet(EXAMPLE).task("speed_step").checks[0]
    return f'"{judge(check, 12.1, truth=9.5, scenario="the 5 rad/s step").feedback}"'


def walkthrough() -> list[str]:
    lines = ["## The example, piece by piece", ""]
    for title, text in WALKTHROUGH:
        lines += [f"**{title}.** {text.replace('{overshoot_sentence}', _overshoot_sentence())}", ""]
    return lines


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
             *walkthrough(),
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
