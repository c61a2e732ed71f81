"""The demo course has the six built-in labs published on first start, and a restart adds nothing twice."""

from __future__ import annotations

from sqlalchemy import func, select

import labs
from app import bootstrap
from app.db import Database
from app.models import Course, LabSheetRecord, Publication


def test_first_start_publishes_the_six_builtin_labs_to_demo_once(tmp_path):
    db = Database(f"sqlite:///{tmp_path / 'd.sqlite3'}")
    db.migrate()
    bootstrap.ensure_labs(db)  # as the server's start does, before the demo accounts exist
    with db.session() as s:
        assert bootstrap.ensure_demo(s, tmp_path) is not None
    bootstrap.ensure_labs(db)  # a second start
    with db.session() as s:
        demo = s.scalar(select(Course).where(Course.name == bootstrap.DEMO_COURSE))
        published = set(s.scalars(select(Publication.lab_id).where(Publication.course_id == demo.id)))
        assert published == {sheet.id for sheet in labs.builtin_sheets()} and len(published) == 6
        assert s.scalar(select(func.count()).select_from(Publication)) == 6
        stored = s.scalars(select(LabSheetRecord)).all()
        assert all(r.builtin for r in stored) and len(stored) == 6
        assert all(labs.parse_sheet(r.source).sha256 == r.sha256 for r in stored)
    db.dispose()
