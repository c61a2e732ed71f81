"""One live session: who owns it, its setup, what drives its rig, and the
sample-index mechanics the streams use. Where its rig's state lives is the
scheduler's business.

Samples are numbered from 0 in the order the rig made them; the index
never restarts (a reset restarts the rig's time ``t``, not the index). The
newest are kept in memory (:mod:`.history`) for the plots and streams; the
rig writes them to disk only while ``recording`` is on (Record on the
bench; a lab session records from its start). A stream keeps only a cursor
into the history, so however many streams watch and however slow they
are, the session holds nothing for them.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from datetime import UTC, datetime
from typing import Any, Literal, Protocol

import numpy as np

from sim.batch import RigBatch
from sim.rigs import RigKind
from sim.settings import Values, masked, nest

from ..models import User
from .hardware import HardwareBinding
from .history import History
from .recording import Recording

Status = Literal["running", "stopped", "faulted"]


@dataclass(frozen=True)
class LabBench:
    """A session opened for a lab: its setup starts from the student's variant; ``locked`` paths stay as set."""

    lab_id: str
    #: The setup the session started from (a session restored from the database: its stored setup).
    base: Values
    #: The paths (the lab's fixes and the student's variant) a PATCH may not change.
    locked: frozenset[str]
    #: The student's own (randomised) parameters, what they are asked to measure: shown to them as null.
    hidden: frozenset[str] = frozenset()


def recorded_columns(kind: RigKind, setup: Values) -> tuple[str, ...]:
    """What a new session records: the rig's signals and the internal signals of the law it opened with
    (``afc.theta1`` …), not those of the five laws that are not running (all 0 there, 40 % of the bytes)."""
    law = f"{setup.get('controller.kind')}."
    return tuple(c for c in kind.columns if "." not in c or c.startswith(law))


def _keep(estop: bool) -> None:
    """Nothing to let go: the rig ready to run is the one the scheduler keeps."""


@dataclass(frozen=True)
class Opening:
    """What :meth:`Backend.open` made ready for a run, for :meth:`Backend.join` to start under the lock."""

    #: The rig to step, when the backend made a new one (a board just connected); None: the parked one.
    batch: RigBatch | None = None
    #: The run restarts the rig's time at 0 (a new segment of the recording).
    from_rest: bool = False
    #: A stop that came while it opened (its message, and whether it was an e-stop): the run must not start.
    cancelled: tuple[str, bool] | None = None
    #: Let go of what was opened when the run does not start (``True``: e-stop it first).
    discard: Callable[[bool], None] = _keep


class Backend(Protocol):
    """What drives a session's rig: the simulator, a registered board or the student's code.

    A session picks one at create (the code backend when the student loads their controller). The
    scheduler steps the batch the backend put in its place (sim's :class:`~sim.batch.RigBatch`:
    ``advance``, ``configure``, ``reset``); the runner drives the rest through these, never asking
    which backend it has. Methods marked *lock* are called with the scheduler's lock held.
    """

    #: None: stepped in a batch with the others of its rig and period; else a group of its own, so tagged.
    group_tag: str | None
    #: Its rows are what a board measured: the columns it cannot measure are NaN by design.
    measured: bool

    async def ready(self, session: LiveSession) -> None:
        """The rig at rest in the scheduler, if this backend keeps one while stopped (a board: not)."""

    async def open(self, session: LiveSession, user: User) -> Opening:
        """Everything slow a run needs, off the lock; a 4xx if it may not run."""

    def join(self, session: LiveSession, opening: Opening) -> dict[str, Any] | None:
        """*lock*: start stepping; the run event's details, or None if it cannot (what was opened let go)."""

    def park(self, session: LiveSession, *, estop: bool = False) -> None:
        """*lock*: stop stepping; the rig's state stays where it rests (a board is closed: motor off)."""

    def close(self, session: LiveSession) -> None:
        """*lock*: the session is deleted or the server stops: let go of the rig for good."""

    def fault(self, session: LiveSession, rows: np.ndarray) -> str:
        """What the student is told when a tick of theirs came back bad (``rows``: its good samples)."""


class LiveSession:
    """A rig of one student's, running or not. Mutated only by the manager and its runner."""

    def __init__(self, *, id: str, owner_id: int, owner_name: str, course_id: int | None,
                 course_name: str | None, name: str, kind: RigKind, setup: Values, seed: int, status: Status,
                 message: str, created_at: datetime, updated_at: datetime, recording: Recording,
                 backend: Backend, history_s: float = 30.0, history_max_bytes: float = 8 * 1024**2,
                 recording_on: bool = False):
        self.id = id
        self.owner_id = owner_id
        self.owner_name = owner_name
        self.course_id = course_id
        self.course_name = course_name
        self.name = name
        self.kind = kind
        self.rig = kind.name
        self.columns: tuple[str, ...] = kind.columns
        self.seed = seed
        self.status: Status = status
        self.message = message
        self.created_at = created_at
        self.updated_at = updated_at
        self.recording = recording
        self.deleted = False
        #: The lab this session was opened for (None: an open bench).
        self.lab: LabBench | None = None
        #: What drives the rig (the simulator, a board, the student's code).
        self.backend = backend
        #: The source of the student's own controller while it drives the rig (app/live/code.py), else None.
        self.code: str | None = None
        #: The registered hardware rig this session drives (None: the simulator).
        self.hardware: HardwareBinding | None = None
        #: Its board link's latest figures (state, fault, jitter, missed deadlines), while it has run.
        self.link: dict[str, Any] | None = None
        #: Samples published to streams; those made while recording_on are in the recording file too.
        self.samples = max(recording.end_index, recording.last_index())
        #: The newest samples (every column), for the plots and streams; set_setup sizes it.
        self.history = History(len(self.columns), 1, self.samples)
        self._history_s, self._history_max_bytes = history_s, history_max_bytes
        self.set_setup(setup)
        #: The rig writes its samples to disk (changed only under the scheduler's lock: a tick sees one value).
        self.recording_on = recording_on
        #: Where each recorded column is in a row of ``columns``.
        self.recorded_index = np.array([self.columns.index(c) for c in recording.columns], dtype=np.intp)
        #: Index of the first sample of the newest published chunk: where a lagging stream skips to.
        self.last_chunk_start = self.samples
        #: Wall-clock (Unix) time at which the newest sample was due in real time.
        self.last_due_s: float | None = None
        #: Bumped on every change of status or setup, so streams know to send a status frame.
        self.version = 0
        self.subscribers = 0
        self.last_activity = time.monotonic()
        #: The sim config the setup builds (None until first needed, for a session restored from the database).
        self.config: Any = None
        self._last_row: np.ndarray | None = None
        self._changed = asyncio.Event()

    @property
    def hidden(self) -> frozenset[str]:
        """The lab's paths shown to the student as null (none on an open bench)."""
        return self.lab.hidden if self.lab is not None else frozenset()

    def log(self, event: str, **extra: Any) -> None:
        """One line in the recording's event log, at the sample index reached."""
        self.recording.log({"index": self.samples, "wall": datetime.now(UTC).isoformat(), "event": event, **extra})

    def set_setup(self, setup: Values) -> None:
        """``setup``: every setting of the rig by its path, validated (sim's :class:`SettingSet`)."""
        self.setup = setup
        self.sample_period_s = self.kind.sample_period_s(setup)
        self.units = self.kind.column_units(setup)
        self.history.max_samples = self._history_samples()  # the same seconds at the new sample period

    def _history_samples(self) -> int:
        """``history_s`` of samples at the sample period, at most ``history_max_bytes`` of them."""
        return max(1, int(min(self._history_s / self.sample_period_s,
                              self._history_max_bytes / (8 * len(self.columns)))))

    def setup_json(self, for_student: bool = False) -> dict[str, Any]:
        """The setup, nested; for the student working a lab, their own parameters as null."""
        return nest(masked(self.setup, self.hidden) if for_student else self.setup)

    @property
    def t_s(self) -> float | None:
        """The rig's time at the newest sample."""
        row = self._last_row
        return float(row[0]) if row is not None else None

    def latest(self) -> dict[str, float] | None:
        """The newest sample by column name (safe to call from another thread)."""
        row = self._last_row
        if row is None:
            return None
        self.last_activity = time.monotonic()  # a 3D view polling this is watching
        sample = dict(zip(self.columns, row.tolist()))
        sample["index"] = float(self.samples - 1)
        return sample

    def touch(self) -> None:
        """Someone is using this session: it is not idle."""
        self.last_activity = time.monotonic()

    def read(self, start: int, stop: int) -> np.ndarray:
        """Rows ``max(start, history.start)..stop-1`` from memory, at most up to what has been published."""
        return self.history.read(start, min(stop, self.samples))

    @property
    def recording_bytes_per_s(self) -> float:
        """What recording this session takes on disk per second of its run (real time: rig time)."""
        return self.recording.row_bytes / self.sample_period_s

    def publish(self, start: int, rows: np.ndarray, last_due_s: float) -> None:
        """Rows ``start..`` are made (and, while recording, in the file); wake the streams."""
        if len(rows):
            self.history.append(start, rows)
            self._last_row = rows[-1].copy()
            self.last_chunk_start = start
            self.samples = start + len(rows)
            self.last_due_s = last_due_s
        self.notify()

    def load_last_row(self) -> None:
        """After a restart: the newest recorded sample is the newest known (the columns not recorded NaN)."""
        end = self.recording.end_index
        if end:
            row = np.full(len(self.columns), np.nan)
            row[self.recorded_index] = self.recording.read(end - 1, end)[0]
            self._last_row = row

    def changed(self) -> None:
        """Status or setup changed: streams send a status frame."""
        self.version += 1
        self.notify()

    def notify(self) -> None:
        event, self._changed = self._changed, asyncio.Event()
        event.set()

    def waiter(self) -> asyncio.Event:
        """Grab before checking for news, then ``await waiter.wait()``: no wake-up is missed."""
        return self._changed

    @contextmanager
    def subscribed(self) -> Iterator[None]:
        self.subscribers += 1
        self.touch()
        try:
            yield
        finally:
            self.subscribers -= 1
            self.touch()

    def status_frame(self) -> dict[str, Any]:
        return {"type": "status", "status": "deleted" if self.deleted else self.status, "message": self.message,
                "samples": self.samples, "sample_period_s": self.sample_period_s, "columns": list(self.columns),
                "units": self.units, "link": self.link, "recording": self.recording_on,
                "recorded_samples": self.recording.count}

    def snapshot(self) -> dict[str, Any]:
        """What the database keeps of this session."""
        return {"id": self.id, "owner_id": self.owner_id, "course_id": self.course_id, "rig": self.rig,
                "name": self.name, "status": self.status, "message": self.message,
                "setup": self.setup_json(), "seed": self.seed, "created_at": self.created_at,
                "updated_at": self.updated_at, "lab_id": self.lab.lab_id if self.lab else None,
                "hardware_id": self.hardware.rig_id if self.hardware and not self.hardware.removed else None}
