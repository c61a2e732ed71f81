"""The ``dynolab`` command: run experiments, serve the lab, manage users."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any


def experiments_error(message: str) -> Exception:
    from sim.errors import SettingError

    return SettingError("--set", message)


def _parse_sets(pairs: Sequence[str]) -> dict[str, str]:
    out = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key:
            raise experiments_error(f"expects KEY=VALUE, got {pair!r}")
        out[key.strip()] = value.strip()
    return out


TABLE_WIDTH = 100


def _format_table(summary: dict[str, dict[str, float]], width: int = TABLE_WIDTH) -> str:
    """One row per variant; one row per metric instead when that would be wider than ``width``."""
    metrics: list[str] = []
    for row in summary.values():
        metrics += [m for m in row if m not in metrics]
    cell = lambda row, m: f"{row[m]:.6g}" if m in row else "—"  # noqa: E731
    first = max(len("variant"), *(len(v) for v in summary))
    cols = [max(12, len(m)) for m in metrics]
    lines = ["  ".join(["variant".ljust(first)] + [m.rjust(c) for m, c in zip(metrics, cols)])]
    for variant, row in summary.items():
        lines.append("  ".join([variant.ljust(first)] + [cell(row, m).rjust(c) for m, c in zip(metrics, cols)]))
    if max(len(line) for line in lines) <= width:
        return "\n".join(lines)
    first = max(len("metric"), *(len(m) for m in metrics))
    cols = [max(12, len(v)) for v in summary]
    lines = ["  ".join(["metric".ljust(first)] + [v.rjust(c) for v, c in zip(summary, cols)])]
    for m in metrics:
        lines.append("  ".join([m.ljust(first)] + [cell(row, m).rjust(c) for row, c in zip(summary.values(), cols)]))
    return "\n".join(lines)


def cmd_experiment(args: argparse.Namespace) -> int:
    from sim import experiments

    if args.list:
        for exp in experiments.available():
            print(f"{exp.name:12s} {exp.title}  [variants: {', '.join(exp.variants)}]")
        return 0
    if not args.name:
        print("dynolab experiment: name an experiment, or --list", file=sys.stderr)
        return 2
    try:
        exp = experiments.get(args.name)
    except experiments.UnknownExperiment as exc:
        print(f"dynolab experiment: {exc}", file=sys.stderr)
        return 2
    if args.params:
        print(json.dumps(exp.describe(), indent=2, ensure_ascii=False))
        return 0
    try:
        result = exp.run(_parse_sets(args.set))
    except experiments.SettingError as exc:
        print(f"dynolab experiment {exp.name}: {exc}", file=sys.stderr)
        return 2
    print(f"{exp.title} — {exp.name}")
    print(_format_table(result.summary))
    if args.csv:
        out = Path(args.csv)
        out.mkdir(parents=True, exist_ok=True)
        for variant, trace in result.traces.items():
            trace.write_csv(out / f"{variant}.csv")
        print(f"wrote {len(result.traces)} CSV files to {out}")
    if args.plot:
        from .figures import plot_experiment

        plot_experiment(exp, result, Path(args.plot))
        print(f"wrote figure {args.plot}")
    return 0


def cmd_settings(args: argparse.Namespace) -> int:
    if args.markdown:
        from .settings_doc import markdown

        print(markdown())
        return 0
    from sim.rigs import RIGS

    out = {name: [s.describe() for s in kind.settings] for name, kind in RIGS.items()}
    print(json.dumps(out, indent=2, ensure_ascii=False))
    return 0


def cmd_lab_sheets(args: argparse.Namespace) -> int:
    from labs.sheet_doc import markdown

    print(markdown())
    return 0


def cmd_lab(args: argparse.Namespace) -> int:
    """``lab validate FILE`` (0 good, 1 issues) and ``lab grade FILE ANSWER --student X`` (0 graded, 2 format)."""
    import labs

    if args.action == "validate":
        issues = labs.validate_sheet(args.file)
        for issue in issues:
            print(issue)
        if issues:
            return 1
        # Past the audit's thresholds is a warning, not an error: the sheet is valid, only less trustworthy.
        audit = _audit(args, labs.load_sheet(args.file))
        for warning in audit.warnings():
            print(f"{args.file}: warning: {warning}")
        skipped = [t.task for t in audit.tasks if t.guess.note.startswith("not audited")]
        if skipped:
            print(f"{args.file}: note: {', '.join(skipped)} run the rig and are not audited here "
                  f"(dynolab lab audit {args.file}, or --run-variants M)")
        print(f"{args.file}: ok")
        return 0
    if args.action == "audit":
        try:
            sheet = labs.load_sheet(args.file)
        except labs.SheetError as exc:
            print(exc, file=sys.stderr)
            return 2
        from labs.audit_doc import table

        audit = _audit(args, sheet)
        print(json.dumps(audit.to_json(), indent=2, ensure_ascii=False) if args.json else table(audit))
        return 0
    try:
        sheet = labs.load_sheet(args.file)
    except labs.SheetError as exc:
        print(exc, file=sys.stderr)
        return 2
    if not args.answer or not args.student or not args.task:
        print("dynolab lab grade: needs ANSWER.json, --task and --student", file=sys.stderr)
        return 2
    try:
        source = _variant_source(sheet, args)
    except ValueError as exc:
        print(f"dynolab lab grade: {exc}", file=sys.stderr)
        return 2
    try:
        answer = json.loads(Path(args.answer).read_text(encoding="utf-8"))
        recording = None
        if isinstance(answer, dict) and "recording" in answer:
            recording = labs.Recording.from_json(answer.pop("recording"))
        doc = labs.grade(sheet, args.task, args.student, answer, recording, variant_source=source).to_json()
    except (OSError, json.JSONDecodeError) as exc:
        print(f"dynolab lab grade: {args.answer}: {exc}", file=sys.stderr)
        return 2
    except labs.SubmissionFormatError as exc:
        print(json.dumps({"error": {"code": "submission_format", "message": exc.message, "field": exc.field}}))
        return 2
    print(json.dumps(doc, indent=2, ensure_ascii=False))
    return 0


def _audit(args: argparse.Namespace, sheet: Any) -> Any:
    from labs.audit import audit_sheet

    run_variants = args.run_variants
    if run_variants is None and args.action == "validate":
        run_variants = 0  # validate stays quick: the rig-running tasks are audited by `lab audit`
    return audit_sheet(sheet, variants=args.variants or (20 if args.action == "validate" else 100),
                       run_variants=run_variants, seed=args.audit_seed, tasks=[args.task] if args.task else None)


def _variant_source(sheet: Any, args: argparse.Namespace) -> Any:
    """The variant to grade on, named explicitly: a seed (offline work, tests) or an exported variant."""
    import labs

    if args.variant_seed is not None and args.variant is not None:
        raise ValueError("give --variant-seed or --variant, not both")
    if args.variant_seed is not None:
        return labs.SheetSeed(args.variant_seed)
    if args.variant is None:
        raise ValueError(f"which variant? --variant-seed N draws one offline (the sheet commits seed {sheet.seed}, "
                         f"which is not the server's draw); --variant FILE.json grades on the variant an "
                         f"instructor exported (GET /api/v1/labs/{sheet.id}/preview?student=NAME)")
    try:
        doc = json.loads(Path(args.variant).read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise ValueError(f"{args.variant}: {exc}") from None
    drawn = doc.get("variant") if isinstance(doc, dict) else None
    if not isinstance(drawn, dict):
        raise ValueError(f"{args.variant}: no 'variant' object (the preview's JSON has one)")
    noise = doc.get("noise_seed") or 0
    if isinstance(noise, bool) or not isinstance(noise, int):
        raise ValueError(f"{args.variant}: noise_seed must be a whole number, got {noise!r}")
    specs = doc.get("specs") or {}
    if not isinstance(specs, dict) or not all(isinstance(v, dict) for v in specs.values()):
        raise ValueError(f"{args.variant}: specs must be an object of tasks' specs (the preview's JSON has one)")
    return labs.GivenVariant(drawn, noise_seed=noise, student=str(doc.get("student") or ""), specs=specs)


def cmd_rig(args: argparse.Namespace) -> int:
    from hardware.emulator import main as emulate

    return emulate(list(args.options))


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="dynolab", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    exp = sub.add_parser("experiment", help="run one of the papers' experiments")
    exp.add_argument("name", nargs="?", help="experiment name (see --list)")
    exp.add_argument("--list", action="store_true", help="list the experiments")
    exp.add_argument("--params", action="store_true", help="print every parameter with default and unit as JSON")
    exp.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a parameter")
    exp.add_argument("--csv", metavar="DIR", help="write VARIANT.csv for each variant into DIR")
    exp.add_argument("--plot", metavar="FILE.png", help="write a figure like the paper's")
    exp.set_defaults(func=cmd_experiment)

    st = sub.add_parser("settings", help="every setting of every rig: path, unit, default, ranges")
    st.add_argument("--markdown", action="store_true", help="as the Markdown of docs/settings.md")
    st.set_defaults(func=cmd_settings)

    ls = sub.add_parser("lab-sheets", help="the lab sheet format: every key, metric and truth, as the Markdown of "
                                           "docs/lab-sheets.md")
    ls.set_defaults(func=cmd_lab_sheets)

    lab = sub.add_parser("lab", help="validate a lab sheet, audit it, or grade an answer offline")
    lab.add_argument("action", choices=("validate", "audit", "grade"))
    lab.add_argument("file", help="the lab sheet (Markdown with YAML front matter)")
    lab.add_argument("answer", nargs="?", help="grade: the answer as JSON")
    lab.add_argument("--task", help="grade: the task's id (audit: only this task)")
    lab.add_argument("--student", help="grade: whose variant to grade on")
    lab.add_argument("--variants", type=int, metavar="N",
                     help="audit (100) and validate (20): made-up students whose variants the audit draws")
    lab.add_argument("--run-variants", type=int, metavar="M",
                     help="audit: of them, for setup and code tasks, which run the rig (default min(N, 20); "
                          "validate: 0, not audited)")
    lab.add_argument("--audit-seed", type=int, default=0, help="audit: another seed draws other students")
    lab.add_argument("--json", action="store_true", help="audit: the figures as JSON")
    lab.add_argument("--variant-seed", type=int, metavar="N", help="grade: draw the variant offline from seed N "
                     "(the sheet's committed seed serves tests; it is not the server's draw)")
    lab.add_argument("--variant", metavar="FILE.json", help="grade: on the variant an instructor exported (the "
                     "preview's JSON: GET /api/v1/labs/ID/preview?student=NAME)")
    lab.set_defaults(func=cmd_lab)

    rig = sub.add_parser("rig", help="the hardware path: run the rig board's firmware emulator",
                         description="dynolab rig emulate [--pty | --port N] [--seed S] [--free-running]: serve the "
                                     "emulated rig board on 127.0.0.1 and print the address to connect to")
    rig.add_argument("action", choices=("emulate",))
    rig.add_argument("options", nargs=argparse.REMAINDER, help="the emulator's options (emulate --help)")
    rig.set_defaults(func=cmd_rig)
    _add_server_commands(sub)
    return parser


def _add_server_commands(sub: argparse._SubParsersAction) -> None:
    try:
        from .server_cli import add_commands
    except ImportError:
        return
    add_commands(sub)
    from .grading_cli import add_commands as add_grading_commands

    add_grading_commands(sub)


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return int(args.func(args) or 0)


if __name__ == "__main__":
    raise SystemExit(main())
