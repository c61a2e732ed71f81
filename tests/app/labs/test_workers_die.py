"""Faults of the grading processes, for real: a worker SIGKILLed mid-grade, a server SIGKILLed between the 202
and the grade, and two `dynolab worker` processes sharing a surge on PostgreSQL. Loopback, bounded in time."""

from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path

from sqlalchemy import select

from app import bootstrap
from app.db import Database
from app.models import Course, Submission
from tests.conftest import load_helper

HERE = Path(__file__).resolve().parent


H = load_helper("grading_helpers", HERE / "grading_helpers.py")
P = load_helper("process_helpers", HERE.parent / "test_process.py")


def _slow_copy(duration_s: float) -> tuple[str, str]:
    """The PID lab with every run ``duration_s`` long, so a grade takes long enough to be killed in."""
    lab_id, source = H.copy_of("pid_tuning", attempts=50, cooldown_s=0)
    for d in ("2.0", "3.0", "4.0", "1.0"):
        source = source.replace(f"duration_s: {d}\n", f"duration_s: {duration_s}\n")
    return lab_id, source


def _row(db: Database, sid: str) -> Submission:
    with db.session() as s:
        return s.get(Submission, sid)


def test_a_worker_killed_mid_grade_is_replaced_and_the_submission_graded_once(make_settings, start_live,
                                                                              tmp_path, wait_for):
    live = start_live(make_settings(tmp_path, grading_workers=1, grading_lease_s=3.0))
    _, teacher = live.user_client("instructor", "k1", "t")
    _, student = live.user_client("student", "k1", "s")
    with teacher, student:
        lab_id, source = _slow_copy(400.0)
        H.upload_and_publish(teacher, source, "k1")
        sid = H.submit(student, lab_id, "speed_step", H.PI_SPEED).json()["id"]
        db = live.app.state.db
        pool = live.app.state.grading.pool
        running = wait_for(lambda: (r := _row(db, sid)).status == "running" and r, timeout=60)
        victim = next(p for p in pool.processes if p.name == running.worker)
        time.sleep(0.3)  # well inside the grade (a 400 s run of three scenarios)
        os.kill(victim.pid, signal.SIGKILL)
        graded = H.wait_graded(student, sid, timeout_s=120)
        assert graded["status"] == "graded"
        row = _row(db, sid)
        assert row.runs == 2, "graded by a second run, after the lease of the killed one ran out"
        assert row.worker != running.worker
        assert victim.pid not in pool.pids and len(pool.pids) == 1  # replaced


def test_a_server_killed_between_the_202_and_the_grade_grades_it_after_restart(tmp_path):
    data = tmp_path / "var"
    data.mkdir()
    db = Database(f"sqlite:///{data / 'dynolab.sqlite3'}")
    db.migrate()
    with db.session() as s:
        bootstrap.add_user(s, "ks", P.PASSWORD, "student", "kc")
        from app.grading.sheets import ensure_builtins

        ensure_builtins(s)
        bootstrap.publish_builtins(s, s.scalar(select(Course).where(Course.name == "kc")), ["pid_tuning"])
    db.dispose()
    served = P.Served(data, DYNOLAB_GRADING_WORKERS="0")  # no worker: the grade cannot come before the kill
    try:
        with served.client("ks") as c:
            r = H.submit(c, "pid_tuning", "position_step", H.PI_SPEED)
            assert r.status_code == 202
            sid = r.json()["id"]
    finally:
        served.kill()
    db = Database(f"sqlite:///{data / 'dynolab.sqlite3'}")
    assert _row(db, sid).status == "queued"
    db.dispose()
    served = P.Served(data, DYNOLAB_GRADING_WORKERS="1")
    try:
        with served.client("ks") as c:
            graded = H.wait_graded(c, sid, timeout_s=120)
            assert graded["status"] == "graded" and graded["points"] is not None
            assert graded["attempt"] == 1
    finally:
        served.stop()


def _worker(env: dict[str, str], log) -> subprocess.Popen:
    return subprocess.Popen([*P.DYNOLAB, "worker"], cwd=P.ROOT, env=env, stdout=log, stderr=subprocess.STDOUT)


def test_two_dynolab_workers_share_a_surge_through_procrastinate(postgres_url, make_settings, start_live,
                                                                 tmp_path, add_users_fast, wait_for):
    live = start_live(make_settings(tmp_path, postgres_url, grading_queue="procrastinate", grading_workers=0))
    _, teacher = live.user_client("instructor", "surge", "t")
    lab_id, source = _slow_copy(20.0)
    with teacher:
        H.upload_and_publish(teacher, source, "surge")
    # Another machine's worker: the server's variant key is given, or it would grade other variants.
    env = P._env(tmp_path / "w", DYNOLAB_DATABASE_URL=postgres_url,
                 DYNOLAB_VARIANT_KEY=live.settings.variants_key.decode())
    logs = [tmp_path / f"worker-{i}.log" for i in range(2)]
    files = [open(log, "w") for log in logs]
    workers = [_worker(env, f) for f in files]
    try:
        # Both listening before the surge, so the test shows sharing, not a race to start.
        wait_for(lambda: all("Starting worker" in log.read_text() for log in logs), timeout=90)
        names = add_users_fast(live, "surge", 8, course="surge")
        ids = []
        for name in names:
            with live.client() as c:
                c.headers.update(live.bearer(name))
                for task in ("speed_step", "position_step", "load_step"):
                    r = H.submit(c, lab_id, task, H.PI_SPEED, key=f"{name}-{task}")
                    assert r.status_code == 202, r.text
                    ids.append(r.json()["id"])
        db = live.app.state.db
        wait_for(lambda: all(_row(db, i).status == "graded" for i in ids), timeout=120, interval=0.25)
        rows = [_row(db, i) for i in ids]
        assert all(r.runs == 1 for r in rows), "each graded once"
        by_worker = {r.worker for r in rows}
        assert len(by_worker) == 2 and all(w.startswith("procrastinate-") for w in by_worker), by_worker
        # A row committed with no job (the server died between the commit and the defer): the sweeper defers it.
        from app.grading import service
        from app.models import User

        with db.session() as s:
            user = s.scalar(select(User).where(User.username == names[0]))
            orphan, _ = service.submit(s, user, lab_id, "derivative_filter", H.PI_KP_KI, None,
                                       key=live.settings.variants_key)
            orphan_id = orphan.id
        wait_for(lambda: _row(db, orphan_id).status == "graded", timeout=60, interval=0.25)
    finally:
        for w in workers:
            w.send_signal(signal.SIGTERM)
        for w in workers:
            try:
                w.wait(timeout=20)
            except subprocess.TimeoutExpired:
                w.kill()
                w.wait()
        for f in files:
            f.close()



def test_a_regrade_goes_through_procrastinate_to_a_dynolab_worker_and_is_graded_once(postgres_url, make_settings,
                                                                                     start_live, tmp_path, wait_for):
    """The instructor's regrade of a task is deferred like a submission: another machine's worker grades it
    again, once, and the trail keeps the grade it had."""
    live = start_live(make_settings(tmp_path, postgres_url, grading_queue="procrastinate", grading_workers=0))
    _, teacher = live.user_client("instructor", "again", "t2")
    alice, a = live.user_client("student", "again", "al")
    lab_id, source = H.copy_of("pid_tuning", cooldown_s=0)
    H.upload_and_publish(teacher, source, "again")
    env = P._env(tmp_path / "w", DYNOLAB_DATABASE_URL=postgres_url,
                 DYNOLAB_VARIANT_KEY=live.settings.variants_key.decode())
    log = tmp_path / "worker.log"
    with open(log, "w") as out:
        worker = _worker(env, out)
        try:
            wait_for(lambda: "Starting worker" in log.read_text(), timeout=90)
            sid = H.submit(a, lab_id, "position_step", H.PI_WEAK).json()["id"]
            first = H.wait_graded(a, sid)
            r = teacher.post(f"/courses/again/labs/{lab_id}/tasks/position_step/regrade")
            assert r.status_code == 202 and r.json() == {"queued": 1}
            db = live.app.state.db
            wait_for(lambda: _row(db, sid).status == "graded" and _row(db, sid).runs == 2, timeout=90, interval=0.25)
            time.sleep(1.0)  # a second delivery of the job, if there were one, would have run by now
            row = _row(db, sid)
            assert row.runs == 2 and row.generation == 1 and row.worker.startswith("procrastinate-")
            trail = teacher.get(f"/submissions/{sid}").json()["trail"]
            assert [(e["kind"], e["old_points"], e["new_points"]) for e in trail] == \
                [("regrade", first["points"], row.points)]
        finally:
            worker.send_signal(signal.SIGTERM)
            try:
                worker.wait(timeout=20)
            except subprocess.TimeoutExpired:
                worker.kill()
                worker.wait()
            teacher.close()
            a.close()
