"""A student's controller as the parent drives it: K scenarios stepped in lock-step, every value checked.

Two backends, one interface (``start``, ``step``, ``close``; a context
manager):

- :class:`SandboxedController` — the student's code in a sandbox
  (:mod:`.launcher`), over the protocol of :mod:`._child` (a shared page
  watched, and pipes slept on);
- :class:`TrustedController` — the same runner code called in this
  process, for the instructor's own reference code and the benchmark's
  baseline. Never for a student's code.

Both take the measurements of K scenarios as a ``(K, len(FIELDS))`` array
and return K volts, finite and clipped to the rig's limits; anything else
is a :class:`~.errors.ControllerFault` with a sentence for the student.
"""

from __future__ import annotations

import json
import math
import os
import select
import struct
from collections.abc import Mapping, Sequence
from typing import Any, NoReturn

import numpy as np

from . import _child as C
from . import launcher as L
from .errors import ControllerFault, SandboxUnavailable

#: Longest controller source accepted (a controller is tens of lines; this is a thousand of them).
MAX_CODE_BYTES = 64 * 1024


def check_code(code: Any) -> str:
    if not isinstance(code, str):
        raise ControllerFault("too_large", "the code must be text")
    if len(code.encode("utf-8", errors="replace")) > MAX_CODE_BYTES:
        raise ControllerFault("too_large", f"the code is longer than {MAX_CODE_BYTES // 1024} KiB")
    return code


def _check_volts(u: Sequence[float], measurements: np.ndarray, limits_v: tuple[float, float]) -> np.ndarray:
    """Finite, then clipped to the rig's limits, as a new array."""
    # Plain floats, not numpy calls: 0.8 µs a period instead of 4.9 for one scenario (measured); a NaN or an
    # inf makes the sum non-finite, and a sum that overflowed from finite values falls to the exact check.
    if not math.isfinite(sum(u)):
        for i, x in enumerate(u):
            if not math.isfinite(x):
                raise ControllerFault("non_finite", f"step() returned {float(x)!r} at t = "
                                                    f"{measurements[i, 0]:.4f} s (scenario {i}); it must return "
                                                    f"a finite number of volts")
    lo, hi = limits_v
    return np.array([lo if x < lo else hi if x > hi else x for x in u])


class SandboxedController:
    """The student's ``Controller`` for ``len(params)`` scenarios, in one sandbox.

    ``params[i]`` is what scenario ``i``'s ``reset(params)`` receives (only
    what a student may know: sample period, loop, limits, the task's
    nominal values). ``limits_v`` clip every output.
    """

    def __init__(self, code: str, params: Sequence[Mapping[str, Any]], limits_v: tuple[float, float],
                 limits: L.Limits | None = None, config: L.SandboxConfig | None = None):
        self.code = check_code(code)
        self.params = [dict(p) for p in params]
        self.k = len(self.params)
        if not self.k:
            raise ValueError("a controller needs at least one scenario")
        self.limits_v = limits_v
        self.limits = limits or L.Limits()
        self.config = config or L.default_config()
        self._run: L.Launched | None = None
        self._meas_at, self._volts_at, self._shared_bytes = C.layout(self.k)
        self._volts = struct.Struct(f"<{self.k}d").unpack_from
        self._words: memoryview | None = None
        self._meas: np.ndarray | None = None
        self._seq = 0
        self._watch = C.Watch(self.config.watch)
        self._poll = select.poll()
        self.output = ""
        self.cpu_s = 0.0
        self.steps = 0
        #: The host uid the code ran as (its slot's), once started.
        self.uid = -1
        self._ready = False
        self._sent: np.ndarray | None = None
        self._runner_schedstat = ""
        #: Seconds spent waiting for ``step()``'s answers (a busy machine's waits included: see :meth:`code_s`).
        self.answered_s = 0.0
        # When ``answered_s`` passes this, the answer budget is looked at (reading /proc only then, not per step).
        self._answer_until = self.limits.answer_s or math.inf
        self._queued_at_ready = 0.0

    def __enter__(self) -> SandboxedController:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def start(self) -> None:
        """Launch, send the code and parameters, wait until every scenario's controller is built and reset."""
        self._run = run = L.launch(self.config, self.limits, self._shared_bytes)
        self.uid = run.slot.uid
        self._poll.register(run.from_child, select.POLLIN)
        os.set_blocking(run.from_child, False)
        self._words = memoryview(run.shared).cast("q")
        self._meas = np.ndarray((self.k, len(C.FIELDS)), np.float64, run.shared, self._meas_at)
        body = json.dumps({"code": self.code, "params": self.params, "watch": self._watch.on}).encode()
        self._write(C.HEADER + C.U32.pack(len(body)) + body)
        # From here the pipe carries only doorbells: never let a runner that does not read them block us.
        os.set_blocking(run.to_child, False)
        first = self._read(1, self.limits.start_s, "loading your code")
        if first == C.ERROR:
            self._error_frame()
        if first != C.READY:
            self._protocol(f"the runner answered {first!r} instead of being ready")
        self._ready = True
        runner = L.children_of(run.proc.pid)  # bwrap's child: the sandbox's pid 1, the runner
        self._runner_schedstat = f"/proc/{runner[0]}/schedstat" if runner else ""
        self._queued_at_ready = self._runner_queued_s()

    def queued_s(self) -> float:
        """Seconds the runner and the calling thread have waited for a CPU so far: a busy machine's time,
        not the code's (a live rig's real-time budget leaves it out)."""
        runner = L.queued_s(self._runner_schedstat) if self._runner_schedstat else 0.0
        return runner + L.queued_s("/proc/thread-self/schedstat")

    def step(self, measurements: np.ndarray) -> np.ndarray:
        """One control period of every scenario: measurements ``(K, len(FIELDS))`` → volts ``(K,)``."""
        assert self._meas is not None and self._run is not None
        self._sent = measurements
        self._meas[...] = measurements
        self._send(C.STEP_KIND)
        began = L._now()
        self._answer(self.limits.step_s, "step()")
        self.answered_s += L._now() - began
        if self.answered_s > self._answer_until:
            self._check_answer_budget()
        self.steps += 1
        # Copied out once, then checked: the runner may write its page again while we look.
        return _check_volts(self._volts(self._run.shared, self._volts_at), measurements, self.limits_v)

    def code_s(self) -> float:
        """Seconds the code has taken answering ``step()`` since it was ready, the runner's waits for a CPU
        left out (ours are not: this thread waits on the pipe, and is queued while it steps the plant)."""
        return max(0.0, self.answered_s - (self._runner_queued_s() - self._queued_at_ready))

    def _runner_queued_s(self) -> float:
        return L.queued_s(self._runner_schedstat) if self._runner_schedstat else 0.0

    def _check_answer_budget(self) -> None:
        budget, spent = self.limits.answer_s, self.code_s()
        if spent > budget:
            assert self._run is not None
            L.kill(self._run, "budget")
            self._fault("timeout", f"your controller took {spent:.1f} s answering step() by t = {self._t:.4f} s, "
                                   f"more than the {budget:.1f} s this task allows (a few times what its reference "
                                   f"controller takes); does step() sleep or wait?")
        # Under budget once the busy machine's share is left out: look again when the rest could be spent.
        self._answer_until = self.answered_s + (budget - spent)

    def reset(self) -> None:
        """Every scenario's controller built and reset afresh (the rig was reset), in the same sandbox."""
        self._send(C.RESET_KIND)
        self._answer(self.limits.start_s, "reset()")

    def peek_output(self) -> str:
        """What the code has printed so far (capped), while it runs."""
        return self._run.output.text(wait_s=0.0) if self._run is not None else self.output

    @property
    def running(self) -> bool:
        """Started and not ended (by close or a fault)."""
        return self._run is not None

    def close(self) -> str:
        """End the sandbox; the student's output (capped). Safe to call twice."""
        run, self._run = self._run, None
        if run is not None:
            self._release_views()
            _, self.cpu_s = L.finish(run)
            self.output = run.output.text()
        return self.output

    @property
    def _t(self) -> float:
        """The time of the period in hand, for messages (0 before the first)."""
        return float(self._sent[0, 0]) if self._sent is not None else 0.0

    def _release_views(self) -> None:
        self._meas = None
        if self._words is not None:
            self._words.release()
            self._words = None

    def _write(self, data: bytes) -> None:
        assert self._run is not None
        try:
            os.write(self._run.to_child, data)
            return
        except BrokenPipeError:
            pass
        self._ended(f"at t = {self._t:.4f} s")

    def _send(self, kind: int) -> None:
        """Message ``kind`` published (its data already in place), the runner woken if it sleeps."""
        words = self._words
        assert words is not None and self._run is not None
        self._seq += 1
        words[C.KIND] = kind
        words[C.SEQ] = self._seq
        if words[C.CHILD_WAITING] or not self._watch.on:
            try:
                os.write(self._run.to_child, C.DOORBELL)
            except BlockingIOError:
                pass  # a full pipe of doorbells it has not read: it has been rung
            except BrokenPipeError:
                self._ended(f"at t = {self._t:.4f} s")

    def _answer(self, deadline_s: float, what: str) -> None:
        """Wait until the runner has answered the message in hand: watch its word, then sleep on the pipe."""
        words = self._words
        assert words is not None and self._run is not None
        n = self._seq
        tries = self._watch.tries()
        for _ in range(tries):
            ack = words[C.ACK]
            if ack == n:
                return
            if ack == -n:
                self._failed()
        if tries:
            self._watch.missed()
        fd = self._run.from_child
        words[C.PARENT_WAITING] = 1
        try:
            end = L._now() + deadline_s
            timeout = 0.001  # short at first: a doorbell can cross our word (see _child.sleep_until_changed)
            pipe_reads = 0 if self._watch.on else C.PIPE_READS
            while True:
                ack = words[C.ACK]
                if ack == n:
                    return
                if ack == -n:
                    self._failed()
                left = end - L._now()
                if left <= 0:
                    L.kill(self._run, "deadline")
                    self._fault("timeout", f"{what} did not answer within {deadline_s:g} s at t = "
                                           f"{self._t:.4f} s (the per-step deadline); an endless loop?")
                if pipe_reads > 0:
                    pipe_reads -= 1
                    ready = True
                else:
                    ready = bool(self._poll.poll(1000.0 * min(timeout, left)))
                    timeout = min(2.0 * timeout, 1.0)
                if ready:
                    try:
                        data = os.read(fd, 65536)
                    except BlockingIOError:
                        data = C.DOORBELL
                    if not data:
                        self._ended(f"during {what} at t = {self._t:.4f} s")
                    rest = data.lstrip(C.DOORBELL)
                    if rest[:1] == C.ERROR:
                        self._error_frame(rest[1:])
                    if rest:
                        self._protocol("the runner wrote something other than a doorbell or an error report")
        finally:
            if self._words is not None:
                words[C.PARENT_WAITING] = 0

    def _failed(self) -> NoReturn:
        """The runner answered with an error: its frame is on the pipe, perhaps behind doorbells."""
        first = self._read(1, 1.0, "the error report", doorbells=True)
        if first[:1] != C.ERROR:
            self._protocol("the runner said it failed but sent no error report")
        self._error_frame(first[1:])

    def _read(self, n: int, deadline_s: float, what: str, doorbells: bool = False) -> bytes:
        """Exactly ``n`` bytes (after any ``doorbells`` before them), or the first byte of an error frame and
        what followed it in the same read."""
        assert self._run is not None
        fd = self._run.from_child
        chunks: list[bytes] = []
        got = 0
        while got < n:
            if not self._poll.poll(deadline_s * 1000.0):
                L.kill(self._run, "deadline")
                self._fault("timeout", f"{what} did not answer within {deadline_s:g} s at t = "
                                       f"{self._t:.4f} s (the per-step deadline); an endless loop?")
            try:
                chunk = os.read(fd, n - got)
            except BlockingIOError:
                continue
            if not chunk:
                self._ended(f"during {what} at t = {self._t:.4f} s")
            if not chunks:
                if doorbells:
                    chunk = chunk.lstrip(C.DOORBELL)
                    if not chunk:
                        continue
                if chunk[:1] == C.ERROR:
                    return chunk
            chunks.append(chunk)
            got += len(chunk)
        return chunks[0] if len(chunks) == 1 else b"".join(chunks)

    def _error_frame(self, already: bytes = b"") -> NoReturn:
        assert self._run is not None
        head = already[:4]
        if len(head) < 4:
            head += self._read(4 - len(head), 1.0, "the error report")
        size = C.U32.unpack(head)[0]
        if size > C.MAX_ERROR_BYTES:
            self._protocol("the runner's error report was too long")
        body = already[4:]
        if len(body) < size:
            body += self._read(size - len(body), 1.0, "the error report")
        try:
            doc = json.loads(body[:size])
            kind, message = str(doc["kind"]), str(doc["message"])
            line = doc.get("line")
            tb = [str(x) for x in doc.get("traceback", [])][:200]
        except (ValueError, KeyError, TypeError):
            self._protocol("the runner's error report was not readable")
        if kind not in ("syntax", "exception", "interface", "bad_output"):
            self._protocol(f"the runner reported an unknown fault {kind!r}")
        self._fault(kind, message, int(line) if isinstance(line, int) else None, tb)

    def _ended(self, when: str) -> NoReturn:
        """The sandbox closed its pipe: say why, as far as the parent can tell."""
        assert self._run is not None
        run = self._run
        killed = run.killed_by
        status, cpu = L.finish(run)
        self._run = None
        self.cpu_s = cpu
        self.output = run.output.text()
        if killed == "wall":
            self._fault("timeout", f"your controller ran out of wall-clock time ({self.limits.wall_limit_s:g} s) "
                                   f"{when}")
        # The CPU limit's SIGKILL is the one kill we do not send (bwrap exits 128 + 9); rusage says so too.
        if cpu >= self.limits.cpu_s - 0.05 or (status == 128 + 9 and not killed):
            self._fault("cpu", f"your controller used its whole CPU budget ({self.limits.cpu_s} s) {when}")
        if not self._ready and any(line.startswith(("bwrap:", "setpriv:", "prlimit:", "env:"))
                                   for line in self.output.splitlines()[:3]):
            # The launch chain's own complaint, before the runner said a word: the machine's, not the student's.
            raise SandboxUnavailable(f"bubblewrap could not start: {self.output.strip()[:500]}")
        self._fault("crashed", f"your controller's process ended {when} (exit status {status}); "
                               f"memory or process limits, or sys.exit/os._exit?")

    def _protocol(self, message: str) -> NoReturn:
        self._fault("protocol", message + " (only the runner may write to its pipe)")

    def _fault(self, kind: Any, message: str, line: int | None = None, tb: list[str] | None = None) -> NoReturn:
        self.close()
        raise ControllerFault(kind, message, line, tb, self.output)


_PROBE = ("class Controller:\n    def reset(self, params):\n        pass\n\n"
          "    def step(self, t, m):\n        return 0.0\n")
#: When each config's sandbox last started and answered (monotonic s): a POST need not launch one each time.
_probed: dict[L.SandboxConfig, float] = {}
PROBE_VALID_S = 60.0


def probe(config: L.SandboxConfig | None = None) -> None:
    """Raise :class:`SandboxUnavailable` (with the reason) unless a sandbox starts and steps here."""
    config = config or L.default_config()
    now = L._now()
    if now - _probed.get(config, -math.inf) < PROBE_VALID_S:
        return
    L.check_host(config)
    try:
        with SandboxedController(_PROBE, [{}], (-1.0, 1.0), config=config) as c:
            c.step(np.zeros((1, len(C.FIELDS))))
    except ControllerFault as fault:
        raise SandboxUnavailable(f"a trivial controller failed in the sandbox: {fault.message}") from None
    _probed[config] = now


class TrustedController:
    """The runner's code called in this process: for the instructor's reference code and baselines only."""

    def __init__(self, code: str, params: Sequence[Mapping[str, Any]], limits_v: tuple[float, float]):
        self.code, self.params, self.limits_v = code, [dict(p) for p in params], limits_v
        self.k = len(self.params)
        self.output = ""
        self._steps: list[Any] = []

    def __enter__(self) -> TrustedController:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def start(self) -> None:
        try:
            cls, lines = C.load(self.code, self.params)
            self._steps = [c.step for c in C.build(cls, self.params, lines)]
        except C.Fault as f:
            raise ControllerFault(f.kind, f.message, f.line, f.tb) from None  # type: ignore[arg-type]

    def step(self, measurements: np.ndarray) -> np.ndarray:
        m = C.Measurements
        u = [0.0] * self.k
        for i, row in enumerate(measurements.tolist()):
            v = self._steps[i](row[0], m(*row))
            u[i] = v if type(v) is float else C.as_volts(v, i, row[0])
        return _check_volts(u, measurements, self.limits_v)

    def close(self) -> str:
        return self.output

