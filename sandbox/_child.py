"""The runner inside the sandbox: loads the student's controller and answers one message per control period.

This file is the only code of ours the sandboxed interpreter runs; it is
bound read-only into the sandbox and imports nothing but the standard
library (numpy only if the student does). The parent imports it too, for
the protocol's constants and :class:`Measurements`, so both ends share one
definition.

The protocol: two pipes and a shared page (their fds given on the command
line; the student's stdout and stderr are a third pipe, size-capped by the
parent).

- parent → child on the pipe, once: ``b"H"``, u32 length, a JSON header
  ``{"code", "params": [one dict per scenario], "watch": bool}``;
- child → parent on the pipe: ``b"R"`` once every scenario's controller is
  built and reset, or an error frame;
- then each control period through the shared memory (:func:`layout`):
  the parent writes K scenarios' rows of measurements, the kind (step or
  reset) and then the message's number ``SEQ``; the child answers with K
  volts and then ``ACK`` = that number (``-number``: an error frame for it is
  on the pipe). A pipe wake-up costs both sides a sleep and a wake (≈ 10 µs a
  period here, as much as a student's PID step), so each side first watches
  the other's word for a while (x86 only: its stores are seen in order) and
  then sleeps on its pipe, saying so in its ``…_WAITING`` word; the other
  side then writes a doorbell byte ``b"D"``;
- an error frame is ``b"E"``, u32 length, JSON
  ``{"kind", "message", "line", "traceback"}``; the child exits after it;
- EOF on fd 3: the child exits.

The parent trusts none of it: every frame is checked for length, every
number for being finite, and the grade is computed on the parent's side.
"""

from __future__ import annotations

import json
import mmap
import os
import select
import struct
import sys
import traceback

#: What the sensors report each period, in this order on the wire (SI units).
FIELDS = ("t", "reference", "angle_rad", "tach_rad_s", "velocity_rad_s", "force_n")
STUDENT_FILE = "controller.py"
CLASS_NAME = "Controller"
IN_FD, OUT_FD, SHARED_FD = 3, 4, 5  # the sandbox's are given on its command line
HEADER, READY, ERROR, DOORBELL = b"H", b"R", b"E", b"D"
STEP_KIND, RESET_KIND = 1, 2
U32 = struct.Struct("<I")
#: The shared memory's 8-byte words: the parent's on one cache line, the child's on the next.
SEQ, KIND, PARENT_WAITING = 0, 1, 2
ACK, CHILD_WAITING = 8, 9
DATA = 16
#: Reads of the other side's word before sleeping (≈ 35 ns each: ≈ 70 µs, a few scenarios' steps).
SPIN_READS = 2000
#: Messages waited for without watching after a watch that missed (the other side had no core: watching
#: would have taken its turn).
SPIN_BACKOFF = 256
#: Non-blocking reads of the doorbell pipe before sleeping on it, where every message rings (≈ 0.3 µs each).
PIPE_READS = 40
#: Where x86's ordering of stores does not hold, every message rings (the pipe orders the memory); the
#: parent says which in the header.
WATCH = os.uname().machine.lower() in ("x86_64", "amd64", "i686", "i386")
#: Longest error frame the parent reads (a traceback of a deep recursion is cut to fit).
MAX_ERROR_BYTES = 64 * 1024


def layout(k: int) -> tuple[int, int, int]:
    """(byte offset of the K × len(FIELDS) measurements, of the K volts, the shared memory's size)."""
    meas = 8 * DATA
    volts = meas + 8 * (-(-k * len(FIELDS) // 8) * 8)
    return meas, volts, max(mmap.PAGESIZE, -(-(volts + 8 * k) // mmap.PAGESIZE) * mmap.PAGESIZE)


class Watch:
    """Whether to watch for the other side's word before sleeping: only while that finds it (a core to
    spare); after a miss, not for the next ``SPIN_BACKOFF`` messages."""

    def __init__(self, on: bool) -> None:
        self.on = on
        self.skip = 0 if on else -1

    def tries(self) -> int:
        if self.skip:
            self.skip -= self.skip > 0
            return 0
        return SPIN_READS

    def missed(self) -> None:
        self.skip = SPIN_BACKOFF


def sleep_until_changed(words: memoryview, index: int, last: int, fd: int, waiting: int,
                        pipe_reads: int = 0) -> int | None:
    """``words[index]`` once it is not ``last``, sleeping on ``fd`` for the doorbell (after ``pipe_reads``
    non-blocking reads of it: cheaper than a sleep when the answer is a few µs away); None at EOF on ``fd``.
    The first sleeps are short: a doorbell can be missed when the other side published just as this one
    said it was waiting (the two stores crossed), and after a few ms each has seen the other's."""
    words[waiting] = 1
    try:
        timeout = 0.001
        while (now := words[index]) == last:
            if pipe_reads > 0:
                pipe_reads -= 1
            elif not select.select([fd], [], [], timeout)[0]:
                timeout = min(2 * timeout, 1.0)
                continue
            try:
                if not os.read(fd, 4096):
                    return None
            except BlockingIOError:
                pass
        return now
    finally:
        words[waiting] = 0


class Measurements:
    """What the rig's instruments give at the start of a control period; never the true state.

    ``reference`` is the loop's reference (rad/s for a speed loop, rad for a
    position loop); ``angle_rad`` the encoder's angle; ``tach_rad_s`` the
    tachometer through the DAQ; ``velocity_rad_s`` the rig's configured
    velocity estimate (tachometer or encoder difference); ``force_n`` the
    load cell through the DAQ (nominal gain).
    """

    __slots__ = ("t", "reference", "angle_rad", "tach_rad_s", "velocity_rad_s", "force_n")

    def __init__(self, t: float, reference: float, angle_rad: float, tach_rad_s: float, velocity_rad_s: float,
                 force_n: float):
        self.t = t
        self.reference = reference
        self.angle_rad = angle_rad
        self.tach_rad_s = tach_rad_s
        self.velocity_rad_s = velocity_rad_s
        self.force_n = force_n

    def __repr__(self) -> str:
        return "Measurements(" + ", ".join(f"{f}={getattr(self, f)!r}" for f in self.__slots__) + ")"


class Fault(Exception):
    """The student's code failed: ``kind`` is syntax, exception, bad_output or interface."""

    def __init__(self, kind: str, message: str, line: int | None = None, tb: list[str] | None = None):
        super().__init__(message)
        self.kind, self.message, self.line, self.tb = kind, message, line, tb or []

    def to_json(self) -> dict:
        return {"kind": self.kind, "message": self.message, "line": self.line, "traceback": self.tb}


def student_traceback(exc: BaseException, source_lines: list[str]) -> tuple[list[str], int | None]:
    """The traceback's frames in the student's file only (ours are not theirs to read), and its last line."""
    frames = [f for f in traceback.extract_tb(exc.__traceback__) if f.filename == STUDENT_FILE]
    out, last = [], None
    for f in frames:
        text = source_lines[f.lineno - 1].strip() if f.lineno and 0 < f.lineno <= len(source_lines) else ""
        out.append(f'  File "{STUDENT_FILE}", line {f.lineno}, in {f.name}' + (f"\n    {text}" if text else ""))
        last = f.lineno
    out.append("".join(traceback.format_exception_only(type(exc), exc)).rstrip())
    return out, last


def describe(value: object) -> str:
    text = repr(value) if not isinstance(value, list | tuple) or len(value) < 8 else \
        f"a {type(value).__name__} of {len(value)} items"
    return text if len(text) <= 80 else text[:77] + "..."


def as_volts(value: object, scenario: int, t: float) -> float:
    if isinstance(value, bool | str | bytes):
        raise Fault("bad_output", f"step() returned {describe(value)} ({type(value).__name__}) at t = {t:.4f} s "
                                  f"(scenario {scenario}); it must return a number of volts")
    try:
        return float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError, OverflowError):
        raise Fault("bad_output", f"step() returned {describe(value)} ({type(value).__name__}) at t = {t:.4f} s "
                                  f"(scenario {scenario}); it must return a number of volts") from None


def load(code: str, params: list[dict]) -> tuple[type, list[str]]:
    """The student's ``Controller`` class, checked for the interface, and the code's lines."""
    lines = code.splitlines()
    try:
        compiled = compile(code, STUDENT_FILE, "exec", dont_inherit=True)
    except SyntaxError as exc:
        where = f" (line {exc.lineno})" if exc.lineno else ""
        text = f": {exc.text.strip()}" if exc.text else ""
        raise Fault("syntax", f"SyntaxError{where}: {exc.msg}{text}", exc.lineno) from None
    namespace: dict = {"__name__": "controller", "__file__": STUDENT_FILE}
    try:
        exec(compiled, namespace)
    except Exception as exc:
        tb, line = student_traceback(exc, lines)
        raise Fault("exception", f"loading your code raised {type(exc).__name__}: {exc}", line, tb) from None
    cls = namespace.get(CLASS_NAME)
    if not isinstance(cls, type):
        raise Fault("interface", f"your code must define a class {CLASS_NAME} with reset(params) and "
                                 f"step(t, measurements)")
    for name in ("reset", "step"):
        if not callable(getattr(cls, name, None)):
            raise Fault("interface", f"class {CLASS_NAME} has no method {name}()")
    return cls, lines


def build(cls: type, params: list[dict], lines: list[str]) -> list:
    """One controller per scenario, each reset with its scenario's parameters."""
    controllers = []
    for p in params:
        try:
            c = cls()
            c.reset(dict(p))
        except Exception as exc:
            tb, line = student_traceback(exc, lines)
            raise Fault("exception", f"{CLASS_NAME}() or reset() raised {type(exc).__name__}: {exc}", line,
                        tb) from None
        controllers.append(c)
    return controllers


def read_exactly(fd: int, n: int) -> bytes | None:
    """``n`` bytes from the non-blocking ``fd`` (None at EOF)."""
    chunks, got = [], 0
    while got < n:
        try:
            chunk = os.read(fd, n - got)
        except BlockingIOError:
            select.select([fd], [], [])
            continue
        if not chunk:
            return None
        chunks.append(chunk)
        got += len(chunk)
    return chunks[0] if len(chunks) == 1 else b"".join(chunks)


def send_error(fault: Fault, n: int = 0, words: memoryview | None = None) -> None:
    """The error frame on the pipe; with ``words``, message ``n`` answered as failed (``ACK`` = ``-n``)."""
    body = json.dumps(fault.to_json()).encode()
    if len(body) > MAX_ERROR_BYTES:
        fault.tb = fault.tb[:3] + ["  ..."] + fault.tb[-3:]
        fault.message = fault.message[:2000]
        body = json.dumps(fault.to_json()).encode()[:MAX_ERROR_BYTES]
    os.write(OUT_FD, ERROR + U32.pack(len(body)) + body)
    if words is not None:
        words[ACK] = -n


def serve() -> None:
    head = read_exactly(IN_FD, 5)
    if head is None or head[:1] != HEADER:
        return
    body = read_exactly(IN_FD, U32.unpack(head[1:])[0])
    if body is None:
        return
    header = json.loads(body)
    params = header["params"]
    k, nf = len(params), len(FIELDS)
    meas_at, volts_at, size = layout(k)
    shared = mmap.mmap(SHARED_FD, size)
    words = memoryview(shared).cast("q")
    try:
        cls, lines = load(header["code"], params)
        steps = [c.step for c in build(cls, params, lines)]
    except Fault as fault:
        send_error(fault)
        return
    os.write(OUT_FD, READY)
    unpack = struct.Struct(f"<{k * nf}d").unpack_from
    pack_into = struct.Struct(f"<{k}d").pack_into
    out = [0.0] * k
    watch, last = Watch(bool(header.get("watch"))), 0
    while True:
        # The parent's next message: watched for a while, then slept for.
        tries = watch.tries()
        for _ in range(tries):
            n = words[SEQ]
            if n != last:
                break
        else:
            if tries:
                watch.missed()
            got = sleep_until_changed(words, SEQ, last, IN_FD, CHILD_WAITING, 0 if watch.on else PIPE_READS)
            if got is None:
                return
            n = got
        last = n
        if words[KIND] == RESET_KIND:
            try:
                steps = [c.step for c in build(cls, params, lines)]
            except Fault as fault:
                send_error(fault, n, words)
                return
        else:
            row = unpack(shared, meas_at)
            for i in range(k):
                t, r, th, tach, vel, f = row[i * nf:(i + 1) * nf]
                try:
                    u = steps[i](t, Measurements(t, r, th, tach, vel, f))
                except BaseException as exc:  # SystemExit too: the student is told, not the parent left guessing
                    tb, line = student_traceback(exc, lines)
                    send_error(Fault("exception", f"step() raised {type(exc).__name__} at t = {t:.4f} s "
                                                  f"(scenario {i}): {exc}", line, tb), n, words)
                    return
                try:
                    out[i] = u if type(u) is float else as_volts(u, i, t)
                except Fault as fault:
                    send_error(fault, n, words)
                    return
            pack_into(shared, volts_at, *out)
        words[ACK] = n
        if words[PARENT_WAITING] or not watch.on:
            os.write(OUT_FD, DOORBELL)


if __name__ == "__main__":
    # argv: the protocol's two pipes' fds, the shared memory's, and the directories that hold numpy (put first
    # on sys.path).
    IN_FD, OUT_FD, SHARED_FD = int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3])
    sys.path[:0] = json.loads(sys.argv[4])
    os.set_blocking(IN_FD, False)
    del sys.argv[1:]
    serve()
