"""The scheduler owns where each session's rig is: parked in a one-row batch while
stopped, a row of its group's batch while running; groups by rig, period and
memory class, so one long repetitive-control memory is not every row's cost."""

from __future__ import annotations

from datetime import UTC, datetime

import numpy as np
import pytest

from app.live.backend import Simulated
from app.live.recording import Recording
from app.live.scheduler import Scheduler
from app.live.session import LiveSession
from sim.rigs import RIGS


async def _nothing(*_args) -> None:
    return None


@pytest.fixture
def scheduler():
    s = Scheduler(0.025, _nothing, _nothing, long_memory_samples=10_000)
    yield s
    s._executor.shutdown()


@pytest.fixture
def make(tmp_path, scheduler):
    def make(name: str, of: str = "fractional", **changes) -> LiveSession:
        kind = RIGS[of]
        setup = kind.validate(changes)
        now = datetime.now(UTC)
        session = LiveSession(id=name, owner_id=1, owner_name="ann", course_id=None, course_name=None, name=name,
                              kind=kind, setup=setup, seed=7, status="stopped", message="", created_at=now,
                              updated_at=now, recording=Recording.create(tmp_path / name, kind.columns, {}),
                              backend=Simulated(scheduler))
        session.config = kind.config(setup)
        scheduler.park(session, kind.batch([session.config], np.random.default_rng(len(name))))
        return session
    return make


def test_running_sessions_are_grouped_by_rig_period_and_memory_class(scheduler, make):
    a, b = make("a"), make("b")
    slow = make("slow", rig={"sample_period_s": 2e-3})
    dyn = make("dyn", "dynamic")
    long_rc = make("rc", controller={"kind": "rc", "rc": {"period_s": 20.0}})  # 20 000 samples of memory
    for s in (a, b, slow, dyn, long_rc):
        scheduler.join(s)
    keys = {k: [m.id for m in g.members] for k, g in scheduler.groups.items()}
    assert keys == {("fractional", 1e-3, False): ["a", "b"], ("fractional", 2e-3, False): ["slow"],
                    ("dynamic", 1e-4, False): ["dyn"], ("fractional", 1e-3, True): ["rc"]}
    assert scheduler.running == 5
    # The short-memory group carries no long memory row.
    short = scheduler.groups[("fractional", 1e-3, False)].batch
    assert short.memory.shape[1] < 10_000  # sim's own array, looked at only to measure what it costs


def test_leaving_parks_the_state_and_an_empty_group_goes(scheduler, make):
    a, b = make("a"), make("b")
    scheduler.join(a)
    scheduler.join(b)
    group = scheduler.groups[("fractional", 1e-3, False)]
    group.batch.advance(500)
    scheduler.leave(a)
    assert [m.id for m in group.members] == ["b"] and not scheduler.is_running(a) and scheduler.has(a)
    scheduler.leave(b)
    assert scheduler.groups == {} and scheduler.running == 0
    # a's rig kept its time: joining again goes on from t = 0.5 s.
    scheduler.join(a)
    out = scheduler.groups[("fractional", 1e-3, False)].batch.advance(1)
    assert out[0, 0, 0] == pytest.approx(0.5)


def test_a_new_period_or_memory_moves_a_running_session_to_its_group(scheduler, make):
    a, b = make("a"), make("b")
    scheduler.join(a)
    scheduler.join(b)
    kind = RIGS["fractional"]
    a.set_setup(kind.validate({"controller": {"kind": "rc", "rc": {"period_s": 20.0}}}, a.setup))
    a.config = kind.config(a.setup)
    scheduler.configure(a, a.config)
    assert {k: [m.id for m in g.members] for k, g in scheduler.groups.items()} == {
        ("fractional", 1e-3, False): ["b"], ("fractional", 1e-3, True): ["a"]}


def test_drop_forgets_a_deleted_session_running_or_not(scheduler, make):
    a, b = make("a"), make("b")
    scheduler.join(a)
    scheduler.drop(a)
    scheduler.drop(b)
    assert not scheduler.has(a) and not scheduler.has(b) and scheduler.groups == {}
