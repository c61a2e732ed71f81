"""``grade_submission(id)``: the one job every backend runs — claim the row, grade it, write the grade once.

The submission row is the truth. A worker claims it with a lease (an
``UPDATE … WHERE status = 'queued' OR the lease has run out``), so a
worker that dies mid-grade leaves a row that another worker claims again
once the lease passes. The grade is written by ``UPDATE … WHERE status !=
'graded' AND generation = <the one claimed>``: however many times a job
runs (a redelivered job, a lease that ran out under a slow worker), one
grade is written, and a run from before a regrade cannot overwrite it.
"""

from __future__ import annotations

import io
import json
import logging
from datetime import timedelta
from typing import Any

import numpy as np
from sqlalchemy import and_, case, func, or_, select, update
from sqlalchemy.orm import aliased

import labs

from ..db import Database
from ..models import LabSheetRecord, Submission, User, utcnow
from . import trail
from .sheets import parse, variant_source

log = logging.getLogger(__name__)

#: A job not finished in this long is taken as its worker's death, and run again.
DEFAULT_LEASE_S = 120.0


def pack_recording(recording: labs.Recording) -> bytes:
    """A window of a student's recording as it is kept in the submission row (npz: any worker can read it)."""
    out = io.BytesIO()
    np.savez_compressed(out, samples=recording.samples, columns=np.array(json.dumps(list(recording.columns))),
                        setup=np.array(json.dumps(dict(recording.setup))))
    return out.getvalue()


def unpack_recording(data: bytes) -> labs.Recording:
    with np.load(io.BytesIO(data)) as z:
        return labs.Recording(samples=z["samples"], columns=tuple(json.loads(str(z["columns"]))),
                              setup=json.loads(str(z["setup"])))


def _claimable(now: Any) -> Any:
    return or_(Submission.status == "queued",
               and_(Submission.status == "running", Submission.lease_until < now))


def claim(db: Database, submission_id: str, worker: str, lease_s: float) -> int | None:
    """Take the row for ``worker``; its generation, or None if it is not ours to grade (done, or leased)."""
    now = utcnow()
    with db.session() as s:
        taken = s.execute(update(Submission).where(Submission.id == submission_id, _claimable(now))
                          .values(status="running", worker=worker[:100], started_at=now,
                                  lease_until=now + timedelta(seconds=lease_s), runs=Submission.runs + 1))
        if not taken.rowcount:  # type: ignore[attr-defined]
            return None
        return s.scalar(select(Submission.generation).where(Submission.id == submission_id))


def _grade(db: Database, submission_id: str, key: bytes) -> dict[str, Any]:
    """The columns to write: the grade, or the error (the student's format or our own)."""
    with db.session() as s:
        row = s.get(Submission, submission_id)
        assert row is not None
        sheet_record = s.get(LabSheetRecord, row.lab_id)
        username = s.scalar(select(User.username).where(User.id == row.user_id))
        answer, task_id, packed, recorded = row.answer, row.task_id, row.recording, row.variant
        # The draw the POST checked and the bench ran: the server's, keyed, for the submission's course.
        source = variant_source(s, key, row.lab_id, row.course_id)
    try:
        if sheet_record is None or username is None:
            raise labs.GraderError(f"submission {submission_id}: its lab or its student is gone")
        sheet = parse(sheet_record.source, sheet_record.id)
        recording = unpack_recording(packed) if packed is not None else None
        if recorded and labs.draw_variant(sheet, username, source) != recorded:
            # What the POST recorded (and the bench ran) is not what this worker draws: its key is another's.
            raise labs.GraderError(f"submission {submission_id}: this worker draws another variant than the one "
                                   f"recorded at submission; is its DYNOLAB_VARIANT_KEY the server's?")
        grade = labs.grade(sheet, task_id, username, answer, recording, variant_source=source)
    except labs.SubmissionFormatError as exc:
        # Caught at the POST almost always; what only a run finds (a setup that diverges to NaN
        # in a hidden scenario) is the student's too, and costs no attempt either.
        return {"status": "error", "error_kind": "format", "error": str(exc),
                "result": {"error": {"code": "submission_format", "message": exc.message, "field": exc.field}}}
    except Exception as exc:
        log.exception("grading submission %s failed", submission_id)
        return {"status": "error", "error_kind": "grader", "error": f"{type(exc).__name__}: {exc}",
                "result": {"error": {"code": "grader", "message": "The grader failed on our side; it has been "
                                                                  "logged and your attempt is not spent.",
                                     "field": None}}}
    doc = grade.to_json()
    prov = doc["provenance"]
    return {"status": "graded", "score": grade.score, "points": grade.points, "max_points": grade.max_points,
            "result": doc, "error": None, "error_kind": None, "sheet_version": str(prov["version"]),
            "sheet_sha256": prov["sheet_sha256"], "seeds": prov["seeds"], "code_version": prov["code_version"]}


def _finish(db: Database, submission_id: str, generation: int, key: bytes) -> bool:
    values = _grade(db, submission_id, key)
    with db.session() as s:
        written = s.execute(update(Submission)
                            .where(Submission.id == submission_id, Submission.status != "graded",
                                   Submission.generation == generation)
                            .values(**values, graded_at=utcnow(), lease_until=None))
        if not written.rowcount:  # type: ignore[attr-defined]
            return False
        # In the grade's own transaction: the trail's new points are posted with it, by this one run.
        trail.post_regrade(s, submission_id, generation, values.get("points"))
        return True


def grade_submission(db: Database, submission_id: str, worker: str = "inline",
                     lease_s: float = DEFAULT_LEASE_S, *, key: bytes) -> bool:
    """Claim, grade and write submission ``submission_id``; True if this call wrote its grade.

    ``key``: the server's variant key (``Settings.variants_key``); a worker with another key grades other
    variants than its students work on, so every worker of a server is given the server's."""
    generation = claim(db, submission_id, worker, lease_s)
    return generation is not None and _finish(db, submission_id, generation, key)


def due(db: Database, limit: int = 8) -> list[str]:
    """Submissions waiting for a worker (queued, or leased by one that has died), in :func:`turns` order."""
    now = utcnow()
    with db.session() as s:
        return list(s.scalars(select(Submission.id).where(_claimable(now)).order_by(*turns(now)).limit(limit)))


def turns(now: Any) -> tuple[Any, ...]:
    """The order students are served in: whoever was served least recently goes first.

    A row's turn is the later of when it was sent and when its student's last grade was written; a
    student with a grade running waits behind everyone else. So Mallory's second submission queues
    behind every one sent while her first ran, and Bea waits for at most one of Mallory's runs however
    many Mallory has queued (issue 20: three sleeping controllers held Bea's setup for 97 s).
    """
    theirs = aliased(Submission)
    last_done = (select(func.max(theirs.graded_at)).where(theirs.user_id == Submission.user_id)
                 .scalar_subquery())
    running = (select(theirs.id).where(theirs.user_id == Submission.user_id, theirs.status == "running",
                                       theirs.lease_until >= now).exists())
    turn = case((last_done > Submission.created_at, last_done), else_=Submission.created_at)
    return case((running, 1), else_=0), turn, Submission.created_at


def own_ahead(db: Database, submission_ids: list[str]) -> dict[str, int]:
    """How many of its own student's submissions wait or run ahead of each of ``submission_ids``.

    Procrastinate's jobs carry ``-own_ahead`` as their priority (:mod:`.pq`): the first submission of a
    student with nothing waiting goes before the second of one with three queued, whenever each was sent.
    """
    if not submission_ids:
        return {}
    theirs = aliased(Submission)
    ahead = (select(func.count(theirs.id))
             .where(theirs.user_id == Submission.user_id, theirs.created_at < Submission.created_at,
                    theirs.status.in_(("queued", "running"))).scalar_subquery())
    with db.session() as s:
        return {sid: int(n) for sid, n in s.execute(select(Submission.id, ahead)
                                                    .where(Submission.id.in_(submission_ids)))}


def grade_next(db: Database, worker: str, lease_s: float = DEFAULT_LEASE_S, *, key: bytes) -> bool:
    """Grade the due submission whose student's turn it is (:func:`turns`); False if there was none."""
    for submission_id in due(db):
        generation = claim(db, submission_id, worker, lease_s)
        if generation is not None:
            _finish(db, submission_id, generation, key)
            return True
    return False  # none, or every one was taken by another worker between the query and the claim
