"""`dynolab submit` (a script's or a course CI's way in) and `dynolab worker` (a Procrastinate grading worker)."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

#: Exit statuses of `dynolab submit`.
EXIT_GRADED, EXIT_USAGE, EXIT_FORMAT, EXIT_FAILED = 0, 2, 3, 4


def add_commands(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("submit", help="submit an answer to a lab task on a server, wait, print the grade")
    p.add_argument("answer", help="the answer as a JSON file (- for stdin)")
    p.add_argument("--server", required=True, help="e.g. http://127.0.0.1:8000")
    p.add_argument("--token", required=True, help="a bearer token (POST /api/v1/auth/token)")
    p.add_argument("--lab", required=True)
    p.add_argument("--task", required=True)
    p.add_argument("--key", help="Idempotency-Key: run again with the same key to get the same submission")
    p.add_argument("--timeout", type=float, default=300.0, help="seconds to wait for the grade (default 300)")
    p.set_defaults(func=cmd_submit)

    w = sub.add_parser("worker", help="grade submissions from the Procrastinate queue on DYNOLAB_DATABASE_URL")
    w.add_argument("--concurrency", type=int, default=1, help="jobs at once in this process (default 1: a "
                   "grade is CPU-bound; run one worker per core instead)")
    w.set_defaults(func=cmd_worker)


def _print_grade(doc: dict) -> None:
    spent = f"attempt {doc['attempt']}" if doc.get("attempt") else "no attempt spent"
    print(f"{doc['lab']}/{doc['task']} {spent}: {doc['status']}"
          + (f", {doc['points']:g}/{doc['max_points']:g} points (score {doc['score']:.3f})"
             if doc.get("points") is not None else ""))
    for c in doc.get("checks") or []:
        print(f"  [{'pass' if c['passed'] else 'FAIL'}] {c['name']}: {c['points']:g} — {c['feedback']}")
    if doc.get("error"):
        print(f"  {doc['error'].get('message')}")


def cmd_submit(args: argparse.Namespace) -> int:
    import httpx

    try:
        text = sys.stdin.read() if args.answer == "-" else Path(args.answer).read_text(encoding="utf-8")
        answer = json.loads(text)
    except (OSError, json.JSONDecodeError) as exc:
        print(f"dynolab submit: {args.answer}: {exc}", file=sys.stderr)
        return EXIT_FORMAT
    headers = {"Authorization": f"Bearer {args.token}"}
    if args.key:
        headers["Idempotency-Key"] = args.key
    base = args.server.rstrip("/") + "/api/v1"
    with httpx.Client(base_url=base, headers=headers, timeout=30.0) as client:
        try:
            r = client.post(f"/labs/{args.lab}/tasks/{args.task}/submissions", json=answer)
        except httpx.HTTPError as exc:
            print(f"dynolab submit: {base}: {exc}", file=sys.stderr)
            return EXIT_FAILED
        if r.status_code == 422:
            err = r.json().get("error", {})
            print(f"format error: {err.get('message')} (field {err.get('field')}); no attempt spent",
                  file=sys.stderr)
            return EXIT_FORMAT
        if r.status_code != 202:
            err = r.json().get("error", {}) if r.headers.get("content-type", "").startswith("application/json") \
                else {}
            print(f"dynolab submit: {r.status_code} {err.get('message', r.text[:200])}", file=sys.stderr)
            return EXIT_FAILED
        sid = r.json()["id"]
        deadline = time.monotonic() + args.timeout
        while True:
            doc = client.get(f"/submissions/{sid}").json()
            if doc.get("status") in ("graded", "error") or time.monotonic() > deadline:
                break
            time.sleep(0.25)
    _print_grade(doc)
    if doc.get("status") == "graded":
        return EXIT_GRADED
    if (doc.get("error") or {}).get("code") == "submission_format":
        return EXIT_FORMAT
    if doc.get("status") not in ("graded", "error"):
        print(f"dynolab submit: not graded within {args.timeout:g} s; submission {sid}", file=sys.stderr)
    return EXIT_FAILED


def cmd_worker(args: argparse.Namespace) -> int:
    import asyncio
    import logging

    from .grading import embedded, pq
    from .settings import Settings

    settings = Settings().resolved()
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(levelname)s %(message)s")
    try:
        # The server's variant key: from DYNOLAB_VARIANT_KEY, or the data directory's file the server made.
        app = pq.make_app(settings.db_url, settings.grading_lease_s, settings.variants_key)
    except ValueError as exc:
        print(f"dynolab worker: {exc}", file=sys.stderr)
        return EXIT_USAGE
    embedded.warm_up()

    async def run() -> None:
        async with app.open_async():
            await pq.ensure_schema(app)
            await app.run_worker_async(queues=[pq.QUEUE], concurrency=args.concurrency,
                                       install_signal_handlers=True)

    asyncio.run(run())
    return 0
