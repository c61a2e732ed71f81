"""Alembic's entry point: run the migrations on the connection the app hands over.

``app.db.Database.migrate`` passes its own connection in
``config.attributes["connection"]``, so a migration uses the app's engine
(and its SQLite pragmas or PostgreSQL search path) and no second URL exists.
"""

from __future__ import annotations

from alembic import context
from sqlalchemy import create_engine

from app.models import Base

config = context.config
target_metadata = Base.metadata


def _run(connection) -> None:
    # Batch mode: SQLite alters a table by copying it, which plain ALTER cannot do there.
    context.configure(connection=connection, target_metadata=target_metadata,
                      render_as_batch=connection.dialect.name == "sqlite")
    with context.begin_transaction():
        context.run_migrations()


connection = config.attributes.get("connection")
if connection is not None:
    _run(connection)
else:  # the `alembic` command line, given -x url=... or sqlalchemy.url
    url = context.get_x_argument(as_dictionary=True).get("url") or config.get_main_option("sqlalchemy.url")
    if not url:
        raise SystemExit("alembic: give the database as -x url=… (or sqlalchemy.url in alembic.ini)")
    engine = create_engine(url)
    with engine.connect() as conn:
        _run(conn)
    engine.dispose()
