"""The database: one engine per app, short sessions, and the schema by Alembic migrations.

Every request opens a session only for its own queries; nothing slow (an
argon2 hash, a rig build) runs while one is open, so the pool is sized for
the request threads and never for the work around them.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from alembic import command
from alembic.config import Config
from alembic.runtime.migration import MigrationContext
from sqlalchemy import create_engine, event, inspect
from sqlalchemy.engine import Connection, Engine, make_url
from sqlalchemy.orm import Session, sessionmaker

from .errors import DiskFull, is_disk_full
from .files import touch_private

MIGRATIONS = Path(__file__).parent / "migrations"
#: The revision a database made by ``create_all`` (before migrations) is at.
BASELINE = "0001"
# A writer waits this long for SQLite's write lock before "database is locked".
SQLITE_BUSY_TIMEOUT_S = 30.0
# Request threads (Starlette's pool has 40) plus the manager's and the logins' own.
POOL_SIZE = 16
POOL_OVERFLOW = 32


class Database:
    """An engine and its session factory; SQLite and PostgreSQL alike."""

    def __init__(self, url: str):
        self.url = url
        if url.startswith("sqlite"):
            path = make_url(url).database
            if path and path != ":memory:":
                # Made 0600 before SQLite opens it; its -wal and -shm files take the database's mode.
                touch_private(Path(path))
                for suffix in ("-wal", "-shm"):
                    if Path(path + suffix).exists():
                        touch_private(Path(path + suffix))
            self.engine: Engine = create_engine(
                url, connect_args={"check_same_thread": False, "timeout": SQLITE_BUSY_TIMEOUT_S},
                pool_size=POOL_SIZE, max_overflow=POOL_OVERFLOW, pool_timeout=30)
            event.listen(self.engine, "connect", _sqlite_pragmas)
        else:
            self.engine = create_engine(url, pool_pre_ping=True, pool_size=POOL_SIZE, max_overflow=POOL_OVERFLOW,
                                        pool_timeout=30)
        self.sessionmaker = sessionmaker(self.engine, expire_on_commit=False)

    def migrate(self, revision: str = "head") -> None:
        """Bring the schema to ``revision`` (a database from before migrations is adopted first)."""
        with self.engine.begin() as conn:
            tables = set(inspect(conn).get_table_names())
            config = alembic_config(conn)
            if "alembic_version" not in tables and "users" in tables:
                command.stamp(config, BASELINE)
            command.upgrade(config, revision)

    def downgrade(self, revision: str = "base") -> None:
        with self.engine.begin() as conn:
            command.downgrade(alembic_config(conn), revision)

    def revision(self) -> str | None:
        with self.engine.connect() as conn:
            return MigrationContext.configure(conn).get_current_revision()

    @contextmanager
    def session(self) -> Iterator[Session]:
        """A session that commits on success and rolls back on error; a full disk is :class:`DiskFull`."""
        with self.sessionmaker() as db:
            try:
                yield db
                db.commit()
            except BaseException as exc:
                db.rollback()
                if isinstance(exc, Exception) and not isinstance(exc, DiskFull) and is_disk_full(exc):
                    raise DiskFull(exc) from exc
                raise

    def dispose(self) -> None:
        self.engine.dispose()


def alembic_config(connection: Connection | None = None) -> Config:
    """Alembic's configuration for DynoLab's migrations, run on ``connection``."""
    config = Config()
    config.set_main_option("script_location", str(MIGRATIONS))
    if connection is not None:
        config.attributes["connection"] = connection
    return config


def _sqlite_pragmas(dbapi_connection: Any, _record: Any) -> None:
    cursor = dbapi_connection.cursor()
    # WAL: readers never wait for the writer, so logged-in reads do not queue behind login writes.
    cursor.execute("PRAGMA journal_mode=WAL")
    cursor.execute(f"PRAGMA busy_timeout={int(SQLITE_BUSY_TIMEOUT_S * 1000)}")
    cursor.execute("PRAGMA foreign_keys=ON")
    cursor.execute("PRAGMA synchronous=NORMAL")
    cursor.close()
