"""The lab audit of every built-in lab at N = 400, with the suite's N = 100 as the baseline in the same run.

For every task: the guessing, copying, reference and honest shares (``labs.audit``) at both sizes, the
computed guess rate against the simulated guessers' with its standard error, and the seconds each audit
took. Tasks that run the rig (setup and code) are audited on ``--run-variants`` students (default 20): at
N = 400 a 100 s repetitive-control run alone is about 45 s of batch stepping per guess.

Prints one JSON document: ``{"n": ..., "baseline_n": 100, "labs": {lab: {"audit": ..., "baseline": ...,
"seconds": ..., "baseline_seconds": ...}}, "agreement": [...]}``. ``agreement`` lists, per answer task, the
computed and simulated guess rates and whether they agree within three standard errors of their difference.

Run: ``.venv/bin/python benchmarks/lab_audit.py [--variants 400] [--run-variants 20] [--labs system_id ...]``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import app  # noqa: E402, F401  (first: numpy with one BLAS thread, see sim/__init__)
import labs  # noqa: E402
from labs.audit import audit_sheet  # noqa: E402
from labs.builtin import LABS  # noqa: E402

BASELINE_N = 100


def _timed(lab: str, n: int, run_n: int) -> tuple[dict, float]:
    t0 = time.perf_counter()
    audit = audit_sheet(labs.builtin_sheet(lab), variants=n, run_variants=run_n)
    return audit.to_json(), time.perf_counter() - t0


def _agreement(lab: str, audit: dict) -> list[dict]:
    out = []
    for t in audit["tasks"]:
        g = t["guess"]
        if t["kind"] != "answer" or g["rate"] is None or g["simulated"] is None:
            continue
        p = (g["rate"] + g["simulated"]) / 2
        se = math.sqrt(max(p * (1 - p), 1 / g["n"]) * (1 / g["n"] + 1 / g["simulated_n"]))
        out.append({"task": f"{lab}/{t['task']}", "computed": g["rate"], "simulated": g["simulated"],
                    "standard_error": se, "agree": abs(g["rate"] - g["simulated"]) <= 3 * se})
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--variants", type=int, default=400)
    parser.add_argument("--run-variants", type=int, default=20)
    parser.add_argument("--labs", nargs="*", default=list(LABS))
    args = parser.parse_args()
    doc: dict = {"n": args.variants, "baseline_n": BASELINE_N, "run_variants": args.run_variants, "labs": {},
                 "agreement": []}
    for lab in args.labs:
        base, base_s = _timed(lab, BASELINE_N, min(args.run_variants, 3))
        audit, secs = _timed(lab, args.variants, args.run_variants)
        doc["labs"][lab] = {"audit": audit, "seconds": round(secs, 2), "baseline": base,
                            "baseline_seconds": round(base_s, 2)}
        doc["agreement"] += _agreement(lab, audit)
        print(f"{lab}: {secs:.1f} s at N = {args.variants}, {base_s:.1f} s at N = {BASELINE_N}", file=sys.stderr)
    print(json.dumps(doc, indent=2, ensure_ascii=False))


if __name__ == "__main__":
    main()
