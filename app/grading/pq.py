"""The at-scale queue: Procrastinate on the PostgreSQL that holds the submissions.

Why Procrastinate: it needs no service beyond the database DynoLab already
runs, and its jobs live in that database, beside the submission rows. The
job only says "grade row X"; :func:`.jobs.grade_submission` claims, grades
and writes once, so a job delivered twice or re-deferred by the sweeper
writes one grade. The job is deferred right after the submission commits;
a server that dies between the two leaves a queued row, which the sweeper
(:mod:`.backend`) defers again (``queueing_lock``: one waiting job per row). Each job's priority
serves students in turn (:func:`defer`).
"""

from __future__ import annotations

import os
import socket
from typing import Any

import procrastinate
from procrastinate.exceptions import AlreadyEnqueued
from sqlalchemy.engine import make_url

from ..db import Database
from .jobs import grade_submission

TASK = "dynolab.grade_submission"
QUEUE = "grading"


def libpq_url(database_url: str) -> str:
    """SQLAlchemy's ``postgresql+psycopg://…?options=…`` as the libpq URI psycopg's pool takes."""
    url = make_url(database_url)
    if url.get_backend_name() != "postgresql":
        raise ValueError(f"Procrastinate needs PostgreSQL; DYNOLAB_DATABASE_URL is {url.get_backend_name()}")
    return url.set(drivername="postgresql").render_as_string(hide_password=False)


def make_app(database_url: str, lease_s: float, key: bytes) -> procrastinate.App:
    """The Procrastinate app with its one task; the task grades on a Database of its own."""
    connector = procrastinate.PsycopgConnector(conninfo=libpq_url(database_url), min_size=1, max_size=4)
    app = procrastinate.App(connector=connector)
    state: dict[str, Database] = {}
    worker = f"procrastinate-{socket.gethostname()}-{os.getpid()}"

    @app.task(name=TASK, queue=QUEUE)
    def grade(submission_id: str) -> None:
        db = state.get("db")
        if db is None:
            db = state["db"] = Database(database_url)
        grade_submission(db, submission_id, worker, lease_s, key=key)

    return app


async def defer(app: procrastinate.App, submission_id: str, own_ahead: int = 0) -> None:
    """One waiting job per submission: a second defer while one waits is a no-op.

    ``own_ahead``: the student's own submissions waiting or running ahead of this one
    (:func:`.jobs.own_ahead`). Procrastinate takes the highest priority first, then the oldest; a priority
    of minus that count serves students in turn (issue 20): Mallory's fourth queued submission waits behind
    Bea's first, which waits for at most the one of Mallory's already running.
    """
    try:
        await (app.configure_task(TASK, queueing_lock=submission_id, priority=-own_ahead)
               .defer_async(submission_id=submission_id))
    except AlreadyEnqueued:
        pass


async def ensure_schema(app: procrastinate.App) -> None:
    """Procrastinate's own tables, made once per database (its schema, not ours: not an Alembic migration)."""
    connector: Any = app.connector
    found = await connector.execute_query_one_async("SELECT to_regclass('procrastinate_jobs') IS NOT NULL AS x")
    if found["x"]:
        return
    async with connector.pool.connection() as conn, conn.transaction():
        # Two processes starting at once: the second waits here, then finds the tables.
        await conn.execute("SELECT pg_advisory_xact_lock(740733)")
        cur = await conn.execute("SELECT to_regclass('procrastinate_jobs') IS NOT NULL")
        row = await cur.fetchone()
        if not row[0]:
            await conn.execute(app.schema_manager.get_schema())
