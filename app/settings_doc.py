"""docs/settings.md: every setting of every rig, as sim declares it (generated, never edited by hand).

``dynolab settings --markdown > docs/settings.md`` writes it; a test checks
the file is what this prints, so the reference cannot drift from the code.
"""

from __future__ import annotations

from sim.rigs import RIGS, RigKind
from sim.settings import Setting


def _range(s: Setting) -> str:
    if s.kind in ("float", "int"):
        return s.range_text()
    if s.kind == "choice":
        return " \\| ".join(f"`{v}`" for v in s.choice_values)
    if s.kind == "points":
        return f"≤ {s.max_items} [t_s, value] pairs"
    return "true \\| false"


def _default(s: Setting) -> str:
    if isinstance(s.default, bool):
        return "true" if s.default else "false"
    if isinstance(s.default, tuple):
        return "[]"
    return f"`{s.default}`" if isinstance(s.default, str) else f"{s.default:g}"


def _when(s: Setting) -> str:
    return "; ".join(f"{w.path} ∈ {{{', '.join(map(str, w.values))}}}" for w in s.when)


def rig_table(kind: RigKind) -> list[str]:
    lines = [f"## `{kind.name}` — {kind.title}", ""]
    rules = kind.settings.loop_unit.rules
    if rules:
        text = "; then ".join(f"by `{path}`: " + ", ".join(f"{k} → {v}" for k, v in m) for path, m in rules)
        lines += [f"`{{loop}}` in a unit is the loop's unit: {text}; otherwise {kind.settings.loop_unit.otherwise}.",
                  ""]
    lines += ["| path | unit | default | valid | slider | applies when | label: meaning |",
              "| --- | --- | --- | --- | --- | --- | --- |"]
    for s in kind.settings:
        slider = f"{s.slider[0]:g} … {s.slider[1]:g}" if s.slider else ""
        lines.append(f"| `{s.path}` | {s.unit} | {_default(s)} | {_range(s)} | {slider} | {_when(s)} | "
                     f"{s.label}: {s.description} |")
    return lines + [""]


def markdown() -> str:
    lines = ["# Rig settings", "",
             "Generated from sim's declarations (`sim/rigs/*/settings.py`) by `dynolab settings --markdown`; "
             "do not edit.",
             "A setting's path is the same in the API (`setup`, nested), `dynolab experiment --set`, a CSV "
             "preamble and a lab sheet. SI units; `(a, b]` excludes `a`. The slider is the range the bench "
             "offers first.", ""]
    for kind in RIGS.values():
        lines += rig_table(kind)
    return "\n".join(lines)
