"""grade_submission writes one grade however often it runs: twice in a row, after a lease ran out under a
slow worker, or from before a regrade. On SQLite and PostgreSQL, no server."""

from __future__ import annotations

import os
import uuid
from collections.abc import Iterator

import pytest
from sqlalchemy import create_engine, select, text

from app import bootstrap
from app.db import Database
from app.errors import Conflict
from app.grading import jobs, regrades, service, sheets, trail
from app.models import Course, GradeOverride, Submission, User

PG_ADMIN_URL = os.environ.get("DYNOLAB_TEST_PG", "postgresql+psycopg://postgres@127.0.0.1:5432/test")
PI = {"setup": {"controller": {"pid": {"kp": 8.0, "ki": 40.0, "kd": 0.0}}}}
#: The server's variant key, as Settings.variants_key gives it.
KEY = b"jobs-test-variant-key"


@pytest.fixture(params=["sqlite", "postgres"], scope="module")
def db(request, tmp_path_factory) -> Iterator[Database]:
    if request.param == "sqlite":
        database = Database(f"sqlite:///{tmp_path_factory.mktemp('jobs') / 'j.sqlite3'}")
        database.migrate()
        yield database
        database.dispose()
        return
    schema = f"dynolab_jobs_{uuid.uuid4().hex[:12]}"
    admin = create_engine(PG_ADMIN_URL, isolation_level="AUTOCOMMIT")
    with admin.connect() as conn:
        conn.execute(text(f'CREATE SCHEMA "{schema}"'))
    database = Database(f"{PG_ADMIN_URL}?options=-csearch_path%3D{schema}")
    database.migrate()
    try:
        yield database
    finally:
        database.dispose()
        with admin.connect() as conn:
            conn.execute(text(f'DROP SCHEMA "{schema}" CASCADE'))
        admin.dispose()


def _submission(db: Database) -> str:
    with db.session() as s:
        sheets.ensure_builtins(s)
        user = bootstrap.add_user(s, f"s-{uuid.uuid4().hex[:6]}", "password-1", "student", "jobs")
        course = s.scalar(select(Course).where(Course.name == "jobs"))
        bootstrap.publish_builtins(s, course, ["pid_tuning"])
        row, _ = service.submit(s, user, "pid_tuning", "position_step", PI, None, key=KEY)
        return row.id


def _instructor(s) -> User:
    return bootstrap.add_user(s, f"t-{uuid.uuid4().hex[:6]}", "password-1", "instructor", "jobs")


def _trail(db: Database, sid: str) -> list[GradeOverride]:
    with db.session() as s:
        return trail.entries(s, [sid]).get(sid, [])


def _row(db: Database, sid: str) -> Submission:
    with db.session() as s:
        return s.get(Submission, sid)


def test_a_job_run_twice_writes_one_grade(db):
    sid = _submission(db)
    assert jobs.grade_submission(db, sid, "w1", key=KEY) is True
    first = _row(db, sid)
    assert first.status == "graded" and first.runs == 1 and first.worker == "w1"
    assert jobs.grade_submission(db, sid, "w2", key=KEY) is False
    again = _row(db, sid)
    assert (again.graded_at, again.worker, again.runs, again.points) == (first.graded_at, "w1", 1, first.points)


def test_a_lease_that_ran_out_lets_another_worker_in_and_only_one_grade_is_written(db):
    sid = _submission(db)
    gen_a = jobs.claim(db, sid, "slow", lease_s=-1.0)  # a lease already over: the worker is taken for dead
    assert gen_a is not None
    assert jobs.claim(db, sid, "other", lease_s=60.0) == gen_a  # re-claimed, same generation
    assert jobs.claim(db, sid, "third", lease_s=60.0) is None  # a live lease keeps everyone else out
    assert jobs._finish(db, sid, gen_a, KEY) is True  # the slow one finishes first: its grade stands
    assert jobs._finish(db, sid, gen_a, KEY) is False  # the other's write finds it graded
    row = _row(db, sid)
    assert row.status == "graded" and row.runs == 2


def test_a_run_from_before_a_regrade_cannot_write_over_it(db):
    sid = _submission(db)
    stale = jobs.claim(db, sid, "before", lease_s=60.0)
    assert jobs._finish(db, sid, stale, KEY) is True
    with db.session() as s:
        assert sid in regrades.of_lab(s, _instructor(s), "pid_tuning", KEY)
    assert _row(db, sid).status == "queued" and _row(db, sid).generation == stale + 1
    assert jobs._finish(db, sid, stale, KEY) is False  # the old generation's write is refused
    assert jobs.grade_submission(db, sid, "after", key=KEY) is True
    row = _row(db, sid)
    assert row.status == "graded" and row.worker == "after"


def test_a_regrade_keeps_the_overridden_grade_in_the_trail_and_posts_the_new_one_once(db):
    """An instructor overrides a grade, then regrades the submission: the trail keeps both, the regrade's entry
    the points it replaced (the override's) and, once graded, the new grade's — posted by the one run that
    wrote it; a redelivered job writes nothing and posts nothing."""
    sid = _submission(db)
    assert jobs.grade_submission(db, sid, "w1", key=KEY) is True
    first = _row(db, sid)
    with db.session() as s:
        teacher = _instructor(s)
        service.override(s, teacher, sid, 1.5, "a typo in the sheet cost points")
    with db.session() as s:
        assert regrades.of_submission(s, teacher, s.get(Submission, sid), KEY, "sheet fixed") == [sid]
    pending = _trail(db, sid)
    assert [(e.kind, e.old_points, e.new_points) for e in pending] == [("override", first.points, 1.5),
                                                                        ("regrade", 1.5, None)]
    assert pending[1].reason == "sheet fixed" and pending[1].generation == first.generation + 1
    assert jobs.grade_submission(db, sid, "w2", key=KEY) is True
    assert jobs.grade_submission(db, sid, "w3", key=KEY) is False  # the job delivered twice
    row = _row(db, sid)
    assert row.status == "graded" and row.worker == "w2" and row.runs == 2
    done = _trail(db, sid)
    assert [(e.kind, e.old_points, e.new_points) for e in done] == [("override", first.points, 1.5),
                                                                     ("regrade", 1.5, row.points)]
    # The regrade's grade counts now, not the override from before it.
    with db.session() as s:
        assert trail.latest_override(s, sid) is None
        assert trail.effective(row, done) == (row.points, False)


def test_a_format_error_or_a_queued_submission_is_not_regraded(db):
    sid = _submission(db)
    with db.session() as s:
        teacher = _instructor(s)
        with pytest.raises(Conflict) as refused:
            regrades.of_submission(s, teacher, s.get(Submission, sid), KEY)
    assert refused.value.code == "not_regradable" and "queued" in str(refused.value)
    assert _trail(db, sid) == []


def test_grade_next_takes_the_oldest_due_row_until_none_is_due(db):
    a, b = _submission(db), _submission(db)
    while jobs.grade_next(db, "n1", key=KEY):
        pass
    assert _row(db, a).status == _row(db, b).status == "graded"
    assert _row(db, a).graded_at <= _row(db, b).graded_at
    assert jobs.due(db) == []


def test_grade_next_serves_students_in_turn_not_in_the_order_they_sent(db):
    """Issue 20: Mallory sends three submissions, then Bea one. Bea's is graded second, right after the one of
    Mallory's that was first: Mallory's others wait their turn behind her."""
    with db.session() as s:
        sheets.ensure_builtins(s)
        course = s.scalar(select(Course).where(Course.name == "jobs"))
        bootstrap.publish_builtins(s, course, ["pid_tuning"])
        mallory, bea = (bootstrap.add_user(s, f"{n}-{uuid.uuid4().hex[:6]}", "password-1", "student", "jobs")
                        for n in ("mallory", "bea"))
        hers = [service.submit(s, mallory, "pid_tuning", "position_step", PI, None, key=KEY)[0].id for _ in range(3)]
        s.flush()
        theirs = service.submit(s, bea, "pid_tuning", "position_step", PI, None, key=KEY)[0].id
    assert jobs.own_ahead(db, [*hers, theirs]) == {hers[0]: 0, hers[1]: 1, hers[2]: 2, theirs: 0}
    while jobs.grade_next(db, "n1", key=KEY):
        pass
    order = sorted([*hers, theirs], key=lambda sid: _row(db, sid).graded_at)
    assert order == [hers[0], theirs, hers[1], hers[2]]
    # Graded, they hold no one up: nothing of theirs is ahead of anything any more.
    assert jobs.own_ahead(db, [*hers, theirs]) == dict.fromkeys([*hers, theirs], 0)


def test_a_worker_with_another_variant_key_refuses_to_grade_rather_than_grade_another_variant(db):
    """A `dynolab worker` started without the server's DYNOLAB_VARIANT_KEY would draw other variants than the
    students' benches ran: it writes a grader error (ours, no attempt spent), never a grade."""
    sid = _submission(db)
    assert jobs.grade_submission(db, sid, "stray", key=b"another-servers-key") is True
    row = _row(db, sid)
    assert row.status == "error" and row.error_kind == "grader" and "DYNOLAB_VARIANT_KEY" in row.error
    assert row.result["error"]["code"] == "grader"
