"""Alembic migrations: empty → head → base on SQLite and PostgreSQL, head equal to the models,
and a database made by ``create_all`` before migrations adopted without losing a row."""

from __future__ import annotations

import os
import uuid
from collections.abc import Iterator
from pathlib import Path

import pytest
from alembic.autogenerate import compare_metadata
from alembic.runtime.migration import MigrationContext
from alembic.script import ScriptDirectory
from sqlalchemy import create_engine, inspect, text

from app import bootstrap
from app.db import Database, alembic_config
from app.models import Base

PG_ADMIN_URL = os.environ.get("DYNOLAB_TEST_PG", "postgresql+psycopg://postgres@127.0.0.1:5432/test")
TABLES = {"courses", "users", "auth_tokens", "live_sessions", "login_failures", "lab_sheets", "lab_publications",
          "lab_variants", "submissions", "grade_overrides", "hardware_rigs", "rig_bookings", "ws_tickets"}
#: The newest revision, as the migrations themselves say (one line of history, no branches).
HEAD = ScriptDirectory.from_config(alembic_config()).get_current_head()


@pytest.fixture(params=["sqlite", "postgres"])
def database(request, tmp_path: Path) -> Iterator[Database]:
    """An empty database: a new SQLite file, or a new PostgreSQL schema dropped afterwards."""
    if request.param == "sqlite":
        db = Database(f"sqlite:///{tmp_path / 'm.sqlite3'}")
        yield db
        db.dispose()
        return
    schema = f"dynolab_mig_{uuid.uuid4().hex[:12]}"
    admin = create_engine(PG_ADMIN_URL, isolation_level="AUTOCOMMIT")
    with admin.connect() as conn:
        conn.execute(text(f'CREATE SCHEMA "{schema}"'))
    db = Database(f"{PG_ADMIN_URL}?options=-csearch_path%3D{schema}")
    try:
        yield db
    finally:
        db.dispose()
        with admin.connect() as conn:
            conn.execute(text(f'DROP SCHEMA "{schema}" CASCADE'))
        admin.dispose()


def _tables(db: Database) -> set[str]:
    return set(inspect(db.engine).get_table_names()) - {"alembic_version"}


def test_empty_to_head_to_base(database: Database):
    assert _tables(database) == set()
    database.migrate()
    assert database.revision() == HEAD
    assert _tables(database) == TABLES
    with database.engine.connect() as conn:
        # What the models declare is what the migrations made: no column, index or type apart.
        assert compare_metadata(MigrationContext.configure(conn), Base.metadata) == []
    with database.session() as s:
        bootstrap.add_user(s, "mig", "password-1", "student", "c")
    database.downgrade("base")
    assert _tables(database) == set() and database.revision() is None
    database.migrate()  # and up again from nothing
    assert _tables(database) == TABLES


def test_downgrade_one_step_and_back_keeps_users(database: Database):
    database.migrate()
    with database.session() as s:
        bootstrap.add_user(s, "keep", "password-1", "student", "c")
    database.downgrade("0001")
    assert "login_failures" not in _tables(database)
    assert {c["name"] for c in inspect(database.engine).get_columns("auth_tokens")} >= {"csrf_token"}
    database.migrate()
    with database.engine.connect() as conn:
        assert conn.execute(text("SELECT username FROM users")).scalars().all() == ["keep"]


def test_a_database_from_before_migrations_is_adopted(database: Database):
    """The tables ``create_all`` made (revision 0001's), with no ``alembic_version``: stamped, then upgraded."""
    database.migrate("0001")
    with database.engine.begin() as conn:
        conn.execute(text("DROP TABLE alembic_version"))
        conn.execute(text("INSERT INTO courses (id, name, created_at) VALUES (1, 'old', CURRENT_TIMESTAMP)"))
        conn.execute(text("INSERT INTO users (id, username, password_hash, role, course_id, created_at) "
                          "VALUES (1, 'veteran', 'x', 'student', 1, CURRENT_TIMESTAMP)"))
    database.migrate()
    assert database.revision() == HEAD
    with database.engine.connect() as conn:
        assert conn.execute(text("SELECT username FROM users")).scalars().all() == ["veteran"]
        assert compare_metadata(MigrationContext.configure(conn), Base.metadata) == []


def test_keyed_variants_give_each_existing_publication_its_own_salt(database: Database):
    """0005 on a database with publications and recorded variants: a salt each, the variants kept (and drawn
    again on their next use, since they were drawn under no salt); down again drops both columns."""
    database.migrate("0004")
    with database.engine.begin() as conn:
        conn.execute(text("INSERT INTO courses (id, name, created_at) VALUES (1, 'c', CURRENT_TIMESTAMP)"))
        conn.execute(text("INSERT INTO users (id, username, password_hash, role, course_id, created_at) "
                          "VALUES (1, 'ann', 'x', 'student', 1, CURRENT_TIMESTAMP)"))
        for lab in ("a", "b"):
            conn.execute(text("INSERT INTO lab_sheets (id, version, title, rig, source, sha256, builtin, created_at, "
                              "updated_at) VALUES (:id, '1', 't', 'fractional', 's', 'h', false, CURRENT_TIMESTAMP, "
                              "CURRENT_TIMESTAMP)"), {"id": lab})
            conn.execute(text("INSERT INTO lab_publications (lab_id, course_id, published_at) "
                              "VALUES (:id, 1, CURRENT_TIMESTAMP)"), {"id": lab})
        conn.execute(text("INSERT INTO lab_variants (lab_id, user_id, \"values\", seed, created_at) "
                          "VALUES ('a', 1, '{}', '6006', CURRENT_TIMESTAMP)"))
    database.migrate()
    with database.engine.connect() as conn:
        salts = conn.execute(text("SELECT variant_salt FROM lab_publications ORDER BY lab_id")).scalars().all()
        assert len(salts) == 2 and len(set(salts)) == 2 and all(len(s) == 16 for s in salts)
        assert conn.execute(text("SELECT seed, publication_id FROM lab_variants")).all() == [("6006", None)]
    database.downgrade("0004")
    assert "variant_salt" not in {c["name"] for c in inspect(database.engine).get_columns("lab_publications")}
    assert "publication_id" not in {c["name"] for c in inspect(database.engine).get_columns("lab_variants")}


def test_the_migrations_are_one_line_of_history_numbered_in_order():
    script = ScriptDirectory.from_config(alembic_config())
    revisions = [r.revision for r in script.walk_revisions()][::-1]
    assert revisions == [f"{i:04d}" for i in range(1, len(revisions) + 1)] and revisions[-1] == HEAD


def test_the_grade_trail_keeps_every_earlier_override_as_one(database: Database):
    """0006 on a database with an override: it is kind "override" after the upgrade (its points still count);
    a regrade's entry, which has no override to become, goes on the way down."""
    database.migrate("0005")
    with database.engine.begin() as conn:
        conn.execute(text("INSERT INTO courses (id, name, created_at) VALUES (1, 'c', CURRENT_TIMESTAMP)"))
        conn.execute(text("INSERT INTO users (id, username, password_hash, role, course_id, created_at) "
                          "VALUES (1, 'ann', 'x', 'student', 1, CURRENT_TIMESTAMP)"))
        conn.execute(text("INSERT INTO lab_sheets (id, version, title, rig, source, sha256, builtin, created_at, "
                          "updated_at) VALUES ('a', '1', 't', 'fractional', 's', 'h', false, CURRENT_TIMESTAMP, "
                          "CURRENT_TIMESTAMP)"))
        conn.execute(text("INSERT INTO submissions (id, lab_id, task_id, user_id, course_id, attempt, answer, status, "
                          "sheet_version, sheet_sha256, variant, created_at, runs, generation) VALUES ('s1', 'a', "
                          "'t', 1, 1, 1, '{}', 'graded', '1', 'h', '{}', CURRENT_TIMESTAMP, 1, 0)"))
        conn.execute(text("INSERT INTO grade_overrides (submission_id, old_points, new_points, reason, created_at) "
                          "VALUES ('s1', 2.0, 4.5, 'units misread', CURRENT_TIMESTAMP)"))
    database.migrate()
    with database.engine.begin() as conn:
        assert conn.execute(text("SELECT kind, new_points, generation FROM grade_overrides")).all() == \
            [("override", 4.5, None)]
        conn.execute(text("INSERT INTO grade_overrides (submission_id, kind, old_points, reason, generation, "
                          "created_at) VALUES ('s1', 'regrade', 4.5, 'sheet fixed', 1, CURRENT_TIMESTAMP)"))
    database.downgrade("0005")
    with database.engine.connect() as conn:
        assert conn.execute(text("SELECT new_points, reason FROM grade_overrides")).all() == [(4.5, "units misread")]
