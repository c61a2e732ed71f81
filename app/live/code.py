"""A live rig driven by the student's own controller: the batch interface over the stepper and the sandbox.

:class:`CodeBatch` is one session's row: :class:`sim.rigs.fractional.stepwise.FractionalStepper`
for the plant (here, in the server), the student's code in a
:class:`sandbox.SandboxedController` for the law, the two in lock-step one
period at a time by the grader's own loop (:func:`labs.code_runs.step_code`,
handed the parameters the grader's controllers get). It implements :mod:`sim.batch`'s interface, so the
scheduler steps it like any rig, as a group of its own (never joined with
other rows). Its ``advance`` keeps to a budget: a controller that cannot
keep real time (on average over a second, or at all within the per-step
deadline) faults its own rig with a sentence saying so; the other rigs lose
at most that one deadline once.

A sandbox is a slot of a small pool (a host uid each), so a stopped rig does
not keep one (:mod:`.sandboxes` says when it goes); the code starts afresh in
a new one on the next Run, and stays loaded all along as far as the student
can tell.
"""

from __future__ import annotations

import asyncio
import dataclasses
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

import sandbox
from labs.code_runs import controller_params, step_code
from sim.rigs.fractional.batch import COLUMNS, SessionConfig
from sim.rigs.fractional.stepwise import FractionalStepper

from ..errors import Conflict, InvalidInput
from ..models import User
from ..settings import Settings
from .backend import Closer, Simulated
from .sandboxes import BenchSandboxes
from .scheduler import Scheduler
from .session import LiveSession, Opening

#: Rigs a student's controller can drive: those with a stepper that keeps the plant here.
CODE_RIGS = ("fractional",)

#: A step of the student's code may take this long before the rig faults (it holds up every rig's tick once).
STEP_DEADLINE_S = 0.1
#: The share of real time the code and the plant together may take, averaged over ``AVERAGE_S``.
REAL_TIME_SHARE = 0.5
AVERAGE_S = 1.0
#: One tick's stepping may overrun its share by this much (a pause of the student's, the first numpy call);
#: beyond it the rig faults at once: this, once, is the most the other rigs wait for it.
SLACK_S = 0.1
#: CPU seconds a live controller may spend in all (a rig runs at most ``max_recording_s``, at this share).
CPU_S = 600


def live_limits() -> sandbox.Limits:
    return sandbox.Limits(cpu_s=CPU_S, start_s=20.0, step_s=STEP_DEADLINE_S, wall_s=24 * 3600.0)


class CodeBatch:
    """One row: the student's controller on their rig. Build with :meth:`start` (off the event loop)."""

    def __init__(self, config: SessionConfig, rng: np.random.Generator, controller: sandbox.SandboxedController):
        self.configs: list[SessionConfig] = [config]
        self.code = controller.code
        self._stepper = FractionalStepper([config], rng)
        self._controller = controller
        #: The sandbox was let go while the rig stood stopped (:meth:`release`); the next run starts a new one.
        self.released = False
        #: A run is being opened on it: not to be let go until it joins (or does not).
        self.pinned = False
        #: Since when it has stood stopped (monotonic s): the longest-stopped is let go first.
        self.idle_since = time.monotonic()
        self.fault: sandbox.ControllerFault | None = None
        #: Seconds spent and periods stepped in the current averaging window.
        self._spent_s, self._stepped = 0.0, 0
        #: The first tick is the code's warm-up (its first numpy call): the per-step deadline alone holds it.
        self._stepped_once = False

    @classmethod
    def start(cls, config: SessionConfig, rng: np.random.Generator, code: str,
              sandbox_config: sandbox.SandboxConfig | None = None) -> CodeBatch:
        """Launch the sandbox and load the code (raises :class:`sandbox.ControllerFault` if it does not load)."""
        # The stepper's compiled parts loaded here, not in the first tick's budget (82 ms, measured).
        warm = FractionalStepper([config], np.random.default_rng(0))
        warm.actuate(np.zeros(1))
        return cls(config, rng, _launch(config, code, sandbox_config))

    @property
    def holds_sandbox(self) -> bool:
        return not self.released and self._controller.running

    def release(self) -> sandbox.SandboxedController:
        """Let the sandbox go (the rig stands stopped); the controller to close off the loop."""
        self.released = True
        return self._controller

    def relaunch(self, sandbox_config: sandbox.SandboxConfig) -> sandbox.SandboxedController:
        """A new sandbox with the code loaded, for :meth:`resume` (blocking: on a thread)."""
        return _launch(self.configs[0], self.code, sandbox_config)

    def resume(self, controller: sandbox.SandboxedController) -> None:
        """Drive the rig with the new sandbox's controller, built and reset afresh; the rig stays where it is."""
        self._controller, self.released, self._stepped_once = controller, False, False

    @property
    def n_sessions(self) -> int:
        return 1

    @property
    def output(self) -> str:
        """What the code printed so far (capped); its last words once it has ended."""
        c = self._controller
        return c.output if not c.running else c.peek_output()

    @property
    def fault_message(self) -> str | None:
        return None if self.fault is None else f"Your controller stopped the rig: {self.fault.message}"

    def configure(self, i: int, config: SessionConfig) -> None:
        self._stepper.configure(i, config)
        self.configs[i] = config

    def reset(self, i: int) -> None:
        """The rig at rest at t = 0 and the student's controller built and reset afresh."""
        self._stepper.reset(i)
        self._stepped_once = False
        if self.fault is None and not self.released:  # a released one is built afresh when it runs
            try:
                self._controller.reset()
            except sandbox.ControllerFault as fault:
                self.fault = fault

    def advance(self, n_steps: int, out: np.ndarray | None = None) -> np.ndarray:
        if out is None:
            out = np.empty((1, n_steps, len(COLUMNS)))
        started, queued, excused = time.perf_counter(), self._controller.queued_s(), 0.0
        dt = self.configs[0].rig.sample_period_s
        budget_s = REAL_TIME_SHARE * n_steps * dt + SLACK_S

        def within_budget(k: int) -> bool:
            nonlocal excused
            if self.fault is None and time.perf_counter() - started - excused > budget_s and self._stepped_once:
                # Over the budget; the code's own time is what is left once the time the runner and this
                # thread waited for a CPU (a busy server, not the student) is taken out.
                excused = self._controller.queued_s() - queued
                own = time.perf_counter() - started - excused
                if own > budget_s:
                    self._too_slow(f"{k} control periods took {1e3 * own:.0f} ms; {n_steps} of them at "
                                   f"{1e6 * dt:.0f} µs may take {1e3 * budget_s:.0f} ms in real time")
            return self.fault is None

        try:
            step_code(self._controller, self._stepper, n_steps, out, within_budget)
        except sandbox.ControllerFault as fault:
            self.fault = fault
        waited = self._controller.queued_s() - queued if self._controller.running else 0.0
        self._keep_time(n_steps, max(0.0, time.perf_counter() - started - waited))
        self._stepped_once = True
        return out

    def _keep_time(self, n_steps: int, spent_s: float) -> None:
        dt = self.configs[0].rig.sample_period_s
        self._spent_s += spent_s
        self._stepped += n_steps
        if self._stepped * dt < AVERAGE_S:
            return
        share = self._spent_s / (self._stepped * dt)
        self._spent_s, self._stepped = 0.0, 0
        if share > REAL_TIME_SHARE and self.fault is None:
            self._too_slow(f"a control period took {1e6 * share * dt:.0f} µs on average over the last second; "
                           f"the rig's period is {1e6 * dt:.0f} µs, of which your code may use "
                           f"{100 * REAL_TIME_SHARE:.0f} %")

    def _too_slow(self, why: str) -> None:
        self.fault = sandbox.ControllerFault("timeout", f"too slow for real time: {why}", output=self.output)
        self._controller.close()

    def faulted(self) -> np.ndarray:
        return np.array([self.fault is not None]) | self._stepper.faulted()

    def take(self, rows: Sequence[int]) -> CodeBatch:
        if list(rows) != [0]:
            raise ValueError("a student's controller drives one rig")
        return self

    def joined(self, others: Sequence[Any]) -> CodeBatch:
        raise ValueError("a rig driven by a student's code is a group of its own")

    def close(self) -> str:
        """End the sandbox (the session is deleted, stopped for good or given back the built-in law)."""
        return self._controller.close()


def _launch(config: SessionConfig, code: str, sandbox_config: sandbox.SandboxConfig | None
            ) -> sandbox.SandboxedController:
    dac = config.rig.daq.dac_range_v
    params = controller_params(config.rig.sample_period_s, dac)
    controller = sandbox.SandboxedController(code, [params], (-dac, dac), live_limits(), sandbox_config)
    controller.start()
    return controller


class Controllers(Simulated):
    """The student-code backend: the simulator's rig with the student's controller in place of its law.

    Loading a controller stops the rig, puts a :class:`CodeBatch` at rest in its place (t = 0) and runs
    it if asked (the manager's :meth:`~app.live.manager.LiveManager.load_code`); unloading gives the rig
    back its built-in law, at rest too. A controller is not kept across a server restart: the session
    comes back with its built-in law.

    A stopped rig's sandbox may be let go (:class:`~app.live.sandboxes.BenchSandboxes`); Run gives it a new
    one, the code loaded afresh, before the rig joins the scheduler.
    """

    #: A rig driven by a student's code steps alone: its batch is one sandboxed controller.
    group_tag: str | None = "code"

    def __init__(self, settings: Settings, scheduler: Scheduler, closer: Closer):
        super().__init__(scheduler)
        self.closer = closer
        self.batches: dict[str, CodeBatch] = {}
        #: The session of each batch (its owner, whether it runs).
        self._sessions: dict[str, LiveSession] = {}
        self.sandboxes = BenchSandboxes(settings, scheduler, closer, self.batches, self._sessions)

    def of(self, session: LiveSession) -> CodeBatch | None:
        return self.batches.get(session.id)

    def check(self, session: LiveSession, code: str) -> str:
        """The code as it will run, or the 422 that refuses it (or a 409: the server holds as many as it can, or
        the session's rig takes no code of its own: the session's state refuses it, not the request's form)."""
        if session.rig not in CODE_RIGS:
            raise Conflict(f"code: a controller of your own drives the {', '.join(CODE_RIGS)} rig only",
                               field="code")
        try:
            code = sandbox.check_code(code)
        except sandbox.ControllerFault as fault:
            raise InvalidInput(f"code: {fault.message}", field="code") from None
        return code

    async def start(self, session: LiveSession, code: str) -> CodeBatch:
        """The student's controller launched on a rig at rest (not yet in the scheduler): 422 if it fails to load."""
        if session.config is None:
            session.config = await asyncio.to_thread(session.kind.config, session.setup)
        config, rng = session.config, np.random.default_rng(session.seed)
        try:
            batch = await self.sandboxes.launch(session, lambda sc: CodeBatch.start(config, rng, code, sc))
        except sandbox.ControllerFault as fault:
            raise InvalidInput(f"code: {fault.report()}", field="code") from None
        self.batches[session.id] = batch
        self._sessions[session.id] = session
        return batch

    async def open(self, session: LiveSession, user: User) -> Opening:
        """A rig whose sandbox was let go gets a new one (the code loaded afresh) before it runs."""
        batch = self.of(session)
        if batch is None:
            return await super().open(session, user)
        batch.pinned = True
        try:
            if batch.released and batch.fault is None:
                try:
                    controller = await self.sandboxes.launch(session, batch.relaunch)
                except sandbox.ControllerFault as fault:
                    batch.fault = fault  # the rig faults on its first tick, with the reason
                else:
                    if self.of(session) is batch:
                        batch.resume(controller)
                    else:  # unloaded or deleted meanwhile
                        self.closer.later(controller.close)
            opening = await super().open(session, user)
        except BaseException:
            batch.pinned = False
            raise

        def discard(estop: bool) -> None:
            batch.pinned = False
            opening.discard(estop)

        return dataclasses.replace(opening, discard=discard)

    def join(self, session: LiveSession, opening: Opening) -> dict[str, Any] | None:
        batch = self.of(session)
        if batch is not None:
            batch.pinned = False
        return super().join(session, opening)

    def park(self, session: LiveSession, *, estop: bool = False) -> None:
        super().park(session, estop=estop)
        batch = self.of(session)
        if batch is not None:
            batch.idle_since = time.monotonic()

    def close(self, session: LiveSession) -> None:
        """The rig taken out; its sandbox ends (off the loop)."""
        batch = self.scheduler.drop(session)
        if isinstance(batch, CodeBatch):
            if self.batches.get(session.id) is batch:
                del self.batches[session.id]
                self._sessions.pop(session.id, None)
            self.closer.later(batch.close)

    def fault(self, session: LiveSession, rows: np.ndarray) -> str:
        batch = self.of(session)
        message = batch.fault_message if batch is not None else None
        return message or super().fault(session, rows)
