"""Issue 20: one student's slow controllers must not hold up everyone's grades.

Mallory, after an honest controller of hers was graded, queues three controllers whose ``step`` sleeps
50 ms (each runs until the sandbox stops it); Bea then sends a setup. Bea's grade comes within 5 s: the
queue serves students in turn, and a code run's time is a few times what the task's reference costs, not
half a minute. Real server, real worker process, real sandbox; on the embedded queue (SQLite) and on
Procrastinate (PostgreSQL, a `dynolab worker`).
"""

from __future__ import annotations

import re
import signal
import subprocess
import time
from pathlib import Path

from app.models import Submission
from labs.builtin.pid_tuning.reference import PI_CODE
from tests.conftest import load_helper, require_sandbox

HERE = Path(__file__).resolve().parent


H = load_helper("grading_helpers", HERE / "grading_helpers.py")
P = load_helper("process_helpers", HERE.parent / "test_process.py")

SLEEPER = '''
import time


class Controller:
    def reset(self, params):
        pass

    def step(self, t, m):
        time.sleep(0.05)
        return 0.0
'''
#: Bea's grade may wait for the one run ahead of her, not for Mallory's queue.
WITHIN_S = 5.0


def _bea_waits_for_mallory(live, course: str) -> tuple[float, list[dict]]:
    """(seconds Bea waited for her grade, Mallory's three grades)."""
    _, teacher = live.user_client("instructor", course, "teacher")
    _, mallory = live.user_client("student", course, "mallory")
    _, bea = live.user_client("student", course, "bea")
    with teacher, mallory, bea:
        # An instructor who lets code be resubmitted at once (a code task's default cooldown is 30 s).
        lab_id, source = H.copy_of("pid_tuning", attempts=10, cooldown_s=0)
        H.upload_and_publish(teacher, source, course)
        # The lab has been in use: Mallory's honest PI was graded first (the worker is warm).
        honest = H.submit(mallory, lab_id, "speed_code", {"code": PI_CODE})
        assert H.wait_graded(mallory, honest.json()["id"], timeout_s=120)["fault"] is None
        sleepers = []
        for _ in range(3):
            r = H.submit(mallory, lab_id, "speed_code", {"code": SLEEPER})
            assert r.status_code == 202, r.text
            sleepers.append(r.json()["id"])
        sent = time.monotonic()
        r = H.submit(bea, lab_id, "speed_step", H.PI_SPEED)
        assert r.status_code == 202, r.text
        # Bounded: what the old queue took (97 s) fails here after 40 s, without waiting it out.
        graded = H.wait_graded(bea, r.json()["id"], timeout_s=40)
        waited = time.monotonic() - sent
        assert graded["status"] == "graded", graded
        theirs = [H.wait_graded(mallory, sid, timeout_s=60) for sid in sleepers]
    rows = _rows(live, [r.json()["id"], *sleepers])
    for name, row in zip(("bea", "sleeper 1", "sleeper 2", "sleeper 3"), rows, strict=True):
        print(f"{name}: sent {row.created_at:%S.%f}, started {row.started_at:%S.%f}, done {row.graded_at:%S.%f}")
    # Bea's turn came after the one sleeper already running, before Mallory's others.
    assert rows[0].graded_at < rows[2].started_at
    return waited, theirs


def _rows(live, ids: list[str]) -> list[Submission]:
    with live.app.state.db.session() as s:
        return [s.get(Submission, sid) for sid in ids]


def _assert_fair(waited: float, sleepers: list[dict]) -> None:
    assert waited < WITHIN_S, f"Bea waited {waited:.1f} s behind Mallory's sleeping controllers"
    for g in sleepers:
        # Each sleeper is stopped after a few seconds of answering step(), and told so with the number.
        assert g["status"] == "graded" and g["fault"]["kind"] == "timeout", g
        said = re.search(r"more than the ([0-9.]+) s this task allows", g["fault"]["message"])
        assert said and float(said.group(1)) < WITHIN_S, g["fault"]["message"]


def test_a_students_sleeping_controllers_do_not_hold_up_anothers_grade(start_live, make_settings, tmp_path):
    require_sandbox()
    live = start_live(make_settings(tmp_path, grading_workers=1))
    waited, sleepers = _bea_waits_for_mallory(live, "fair-embedded")
    print(f"embedded queue: Bea waited {waited:.2f} s")
    _assert_fair(waited, sleepers)


def test_the_same_on_procrastinate_with_a_dynolab_worker(postgres_url, start_live, make_settings, tmp_path,
                                                        wait_for):
    require_sandbox()
    live = start_live(make_settings(tmp_path, postgres_url, grading_queue="procrastinate", grading_workers=0))
    env = P._env(tmp_path / "w", DYNOLAB_DATABASE_URL=postgres_url,
                 DYNOLAB_VARIANT_KEY=live.settings.variants_key.decode())
    log = tmp_path / "worker.log"
    with open(log, "w") as out:
        worker = subprocess.Popen([*P.DYNOLAB, "worker"], cwd=P.ROOT, env=env, stdout=out, stderr=subprocess.STDOUT)
        try:
            wait_for(lambda: "Starting worker" in log.read_text(), timeout=90)
            waited, sleepers = _bea_waits_for_mallory(live, "fair-pq")
        finally:
            worker.send_signal(signal.SIGTERM)
            try:
                worker.wait(timeout=20)
            except subprocess.TimeoutExpired:
                worker.kill()
                worker.wait()
    print(f"procrastinate: Bea waited {waited:.2f} s")
    _assert_fair(waited, sleepers)
