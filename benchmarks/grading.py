"""A deadline surge: 300 students each submit a PID-tuning setup and an AFC task at once (600 submissions).

Against a real ``dynolab serve`` (its own process and data directory,
SQLite in WAL mode) with 1 and then 2 embedded grading workers, over real
HTTP, and prints one JSON document:

- ``floor``: the same 600 graded serially in this process by
  ``labs.grade`` — no HTTP, no database, no queue (after one warm-up grade);
- ``workers_1``, ``workers_2``: the POSTs (all sent at once, 64 connections)
  and the grades: wall time from the first POST to the last grade written,
  grades/s, p50/p99 of POST sent → grade written (the row's ``graded_at``),
  the POSTs' own p50/p99, and any non-202;
- ``ratios``: each wall time over the floor's.

Targets (issue 7): all 600 graded within 30 s, p99 ≤ 20 s, and with 2
workers a wall time ≤ 0.7 × the floor's.

Run: ``.venv/bin/python benchmarks/grading.py [--students 300]``.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import os
import socket
import subprocess
import sys
import tempfile
import time
from datetime import UTC, datetime
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import httpx  # noqa: E402
import numpy as np  # noqa: E402

import app  # noqa: E402, F401  (first: the floor grades with the server's one BLAS thread, see sim/__init__)
from labs.builtin.pid_tuning import reference as pid_reference  # noqa: E402

PASSWORD = "benchmark-password"
COURSE = "surge"
PID_TASK = ("pid_tuning", "speed_step")
AFC_TASK = ("nonlinear", "afc")
PI_SPEED = {"setup": {"controller": {"pid": pid_reference.PI_SPEED}}}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _answers(names: list[str]) -> list[tuple[str, str, str, dict]]:
    """(student, lab, task, answer) × 2 per student: the reference PI gains, and AFC tuned to their load."""
    from labs.builtin.nonlinear.reference import answer as afc_answer

    out = []
    for name in names:
        out.append((name, *PID_TASK, PI_SPEED))
        out.append((name, *AFC_TASK, afc_answer("afc", name)))
    return out


def _prepare(data_dir: Path, n: int) -> tuple[list[str], dict[str, str]]:
    """``n`` students (one password hash) with bearer tokens made in the database, the labs published."""
    from sqlalchemy import select

    from app import bootstrap
    from app.db import Database
    from app.grading.sheets import ensure_builtins
    from app.models import Course, User
    from app.security import KIND_BEARER, hash_password, issue_token
    from app.settings import Settings

    settings = Settings(data_dir=data_dir, demo=False).resolved()
    db = Database(settings.db_url)
    db.migrate()
    names = [f"student{i:03d}" for i in range(n)] + ["warmup"]
    password_hash = hash_password(PASSWORD)
    tokens = {}
    with db.session() as s:
        ensure_builtins(s)
        first = bootstrap.add_user(s, "teacher", PASSWORD, "instructor", COURSE)
        course = s.scalar(select(Course).where(Course.name == COURSE))
        bootstrap.publish_builtins(s, course, [PID_TASK[0], AFC_TASK[0]])
        users = [User(username=name, password_hash=password_hash, role="student", course_id=first.course_id)
                 for name in names]
        s.add_all(users)
        s.flush()
        for u in users:
            tokens[u.username] = issue_token(s, u, KIND_BEARER, settings.secret, 3600.0)[0]
    db.dispose()
    return names[:-1], tokens


class Server:
    def __init__(self, data_dir: Path, workers: int):
        self.port = _free_port()
        env = {k: v for k, v in os.environ.items() if not k.startswith("DYNOLAB_") or k == "DYNOLAB_NUMBA_CACHE"}
        env.update({"DYNOLAB_DATA_DIR": str(data_dir), "DYNOLAB_DEMO": "0",
                    "DYNOLAB_GRADING_WORKERS": str(workers), "PYTHONPATH": str(ROOT)})
        self.log = open(data_dir / f"serve-{workers}.log", "w")
        self.proc = subprocess.Popen([sys.executable, "-m", "app.cli", "serve", "--port", str(self.port),
                                      "--log-level", "warning"], cwd=ROOT, env=env, stdout=self.log,
                                     stderr=subprocess.STDOUT)
        self.base = f"http://127.0.0.1:{self.port}/api/v1"
        deadline = time.monotonic() + 120
        while True:
            with contextlib.suppress(httpx.HTTPError):
                if httpx.get(self.base + "/auth/me", timeout=1).status_code == 401:
                    return
            if self.proc.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError("server did not start; see " + self.log.name)
            time.sleep(0.1)

    def stop(self) -> None:
        self.proc.terminate()
        try:
            self.proc.wait(30)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        self.log.close()


def _graded_at(db_url: str, ids: list[str]) -> dict[str, datetime]:
    from sqlalchemy import create_engine, text

    engine = create_engine(db_url)
    with engine.connect() as conn:
        rows = conn.execute(text("SELECT id, graded_at, status FROM submissions WHERE status IN ('graded', 'error')"))
        out = {}
        for sid, at, status in rows:
            if isinstance(at, str):
                at = datetime.fromisoformat(at)
            out[sid] = (at if at.tzinfo else at.replace(tzinfo=UTC), status)
    engine.dispose()
    wanted = set(ids)
    return {k: v for k, v in out.items() if k in wanted}


async def _surge(base: str, tokens: dict[str, str], jobs: list[tuple[str, str, str, dict]]):
    # aiohttp, not httpx, for the 600 POSTs: on this machine httpx's client took 9.7 ms of CPU a POST (more
    # than the server's 7), on the same two cores the server and workers are measured on.
    import aiohttp

    connector = aiohttp.TCPConnector(limit=64)
    timeout = aiohttp.ClientTimeout(total=120)
    async with aiohttp.ClientSession(base_url=base + "/", connector=connector, timeout=timeout) as client:
        async def post(student: str, lab: str, task: str, answer: dict):
            # As a script should: a dropped connection is retried with the same Idempotency-Key,
            # which returns the submission the first try may have filed, never a second one.
            headers = {"Authorization": f"Bearer {tokens[student]}", "Idempotency-Key": f"{student}/{task}"}
            sent = time.time()
            for retry in range(4):
                try:
                    async with client.post(f"labs/{lab}/tasks/{task}/submissions", json=answer,
                                           headers=headers) as r:
                        status, body = r.status, await r.json(content_type=None)
                    break
                except aiohttp.ClientConnectionError:
                    if retry == 3:
                        raise
                    await asyncio.sleep(0.5)
            return (sent, time.time(), status, (body.get("id") if status == 202 else body), retry)

        return await asyncio.gather(*(post(*job) for job in jobs))


def _warm(base: str, token: str) -> None:
    """One grade of each task before the surge, so the workers' kernels are loaded."""
    from labs.builtin.nonlinear.reference import answer as afc_answer

    headers = {"Authorization": f"Bearer {token}"}
    for (lab, task), answer in ((PID_TASK, PI_SPEED), (AFC_TASK, afc_answer("afc", "warmup"))):
        sid = httpx.post(f"{base}/labs/{lab}/tasks/{task}/submissions", json=answer, headers=headers,
                         timeout=60).json()["id"]
        deadline = time.monotonic() + 120
        while httpx.get(f"{base}/submissions/{sid}", headers=headers, timeout=60).json()["status"] not in (
                "graded", "error"):
            if time.monotonic() > deadline:
                raise RuntimeError("warm-up grade did not arrive")
            time.sleep(0.1)


def _pct(x: list[float], q: float) -> float:
    return round(float(np.percentile(x, q)), 3) if x else float("nan")


def run_queue(workers: int, n: int, timeout_s: float) -> dict:
    from app.settings import Settings

    with tempfile.TemporaryDirectory(prefix="dynolab-grading-") as tmp:
        data = Path(tmp)
        names, tokens = _prepare(data, n)
        jobs = _answers(names)
        db_url = Settings(data_dir=data).resolved().db_url
        server = Server(data, workers)
        try:
            _warm(server.base, tokens["warmup"])
            began = time.time()
            results = asyncio.run(_surge(server.base, tokens, jobs))
            posted = time.time()
            ids = [r[3] for r in results if r[2] == 202]
            deadline = time.monotonic() + timeout_s
            graded: dict = {}
            while time.monotonic() < deadline:
                graded = _graded_at(db_url, ids)
                if len(graded) == len(ids):
                    break
                time.sleep(0.25)
        finally:
            server.stop()
            log_text = (data / f"serve-{workers}.log").read_text()
    if log_text.strip():
        print(f"--- server log ({workers} workers) ---\n{log_text[-3000:]}", file=sys.stderr)
    sent = {r[3]: r[0] for r in results if r[2] == 202}
    latency = [(graded[i][0].timestamp() - sent[i]) for i in graded]
    last = max((g[0].timestamp() for g in graded.values()), default=float("nan"))
    wall = last - began
    return {"workers": workers, "submissions": len(jobs), "accepted": len(ids), "graded": len(graded),
            "errors": sum(1 for g in graded.values() if g[1] == "error"),
            "non_202": sorted({r[2] for r in results if r[2] != 202}),
            "retried_posts": sum(1 for r in results if r[4]),
            "posts_wall_s": round(posted - began, 3),
            "post_p50_s": _pct([r[1] - r[0] for r in results], 50),
            "post_p99_s": _pct([r[1] - r[0] for r in results], 99),
            "wall_s": round(wall, 3), "grades_per_s": round(len(graded) / wall, 2) if wall > 0 else None,
            "p50_s": _pct(latency, 50), "p99_s": _pct(latency, 99)}


def run_floor(n: int) -> dict:
    import labs

    names = [f"student{i:03d}" for i in range(n)]
    jobs = _answers(names)
    sheets = {lab: labs.builtin_sheet(lab) for lab in (PID_TASK[0], AFC_TASK[0])}
    labs.grade(sheets[PID_TASK[0]], PID_TASK[1], "warmup", PI_SPEED)
    began = time.perf_counter()
    scores = [labs.grade(sheets[lab], task, student, answer).score for student, lab, task, answer in jobs]
    wall = time.perf_counter() - began
    return {"submissions": len(jobs), "wall_s": round(wall, 3), "grades_per_s": round(len(jobs) / wall, 2),
            "mean_score": round(float(np.mean(scores)), 4)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--students", type=int, default=300)
    parser.add_argument("--timeout-s", type=float, default=180.0)
    args = parser.parse_args()
    floor = run_floor(args.students)
    out = {"students": args.students, "cpus": os.cpu_count(), "floor": floor}
    for workers in (1, 2):
        out[f"workers_{workers}"] = run_queue(workers, args.students, args.timeout_s)
    out["ratios"] = {f"workers_{w}_wall_over_floor": round(out[f"workers_{w}"]["wall_s"] / floor["wall_s"], 3)
                     for w in (1, 2)}
    w2 = out["workers_2"]
    out["targets"] = {"all_graded_within_30_s": w2["graded"] == w2["submissions"] and w2["wall_s"] <= 30,
                      "p99_at_most_20_s": w2["p99_s"] <= 20,
                      "two_workers_at_most_0.7_floor": out["ratios"]["workers_2_wall_over_floor"] <= 0.7}
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
