"""The runner inside the sandbox: loads the student's controller and answers one message per control period.

This file is the only code of ours the sandboxed interpreter runs; it is
bound read-only into the sandbox and imports nothing but the standard
library (numpy only if the student does). The parent imports it too, for
the protocol's constants and :class:`Measurements`, so both ends share one
definition.

The protocol, on two pipes (their fds given on the command line; the
student's stdout and stderr are a third, size-capped by the parent):

- parent → child, once: ``b"H"``, u32 length, a JSON header
  ``{"code", "params": [one dict per scenario]}``;
- child → parent: ``b"R"`` once every scenario's controller is built and
  reset, or an error frame;
- then, per control period, parent → child: ``b"S"`` + ``K × len(FIELDS)``
  float64 (K scenarios, each its row of measurements); child → parent
  ``b"U"`` + K float64 volts, or an error frame;
- or parent → child ``b"Z"``: every controller built and reset afresh (the
  rig was reset); child → parent ``b"R"`` or an error frame;
- an error frame is ``b"E"``, u32 length, JSON
  ``{"kind", "message", "line", "traceback"}``; the child exits after it;
- EOF on fd 3: the child exits.

The parent trusts none of it: every frame is checked for length, every
number for being finite, and the grade is computed on the parent's side.
"""

from __future__ import annotations

import json
import os
import select
import struct
import sys
import traceback

#: What the sensors report each period, in this order on the wire (SI units).
FIELDS = ("t", "reference", "angle_rad", "tach_rad_s", "velocity_rad_s", "force_n")
STUDENT_FILE = "controller.py"
CLASS_NAME = "Controller"
IN_FD, OUT_FD = 3, 4  # the sandbox's are given on its command line
HEADER, READY, STEP, RESET, VOLTS, ERROR = b"H", b"R", b"S", b"Z", b"U", b"E"
U32 = struct.Struct("<I")
#: Non-blocking reads tried before sleeping in select for the parent's next message.
SPIN_READS = 40
#: Longest error frame the parent reads (a traceback of a deep recursion is cut to fit).
MAX_ERROR_BYTES = 64 * 1024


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


class Spin:
    """Whether to try a few non-blocking reads before sleeping: only while that finds the message (on a
    machine with a core to spare); after a miss, not for the next ``BACKOFF`` messages."""

    BACKOFF = 256

    def __init__(self) -> None:
        self.skip = 0

    def tries(self) -> int:
        if self.skip:
            self.skip -= 1
            return 0
        return SPIN_READS

    def missed(self) -> None:
        self.skip = self.BACKOFF


SPIN = Spin()


def read_exactly(fd: int, n: int) -> bytes | None:
    """``n`` bytes from ``fd`` (None at EOF); the fd is non-blocking (:class:`Spin`)."""
    chunks, got, tries = [], 0, SPIN.tries()
    while got < n:
        try:
            chunk = os.read(fd, n - got)
        except BlockingIOError:
            if tries > 0:
                tries -= 1
            else:
                if tries == 0:
                    SPIN.missed()
                    tries = -1
                select.select([fd], [], [])
            continue
        if not chunk:
            return None
        chunks.append(chunk)
        got += len(chunk)
    return chunks[0] if len(chunks) == 1 else b"".join(chunks)


def send_error(fault: Fault) -> None:
    body = json.dumps(fault.to_json()).encode()
    if len(body) > MAX_ERROR_BYTES:
        fault.tb = fault.tb[:3] + ["  ..."] + fault.tb[-3:]
        fault.message = fault.message[:2000]
        body = json.dumps(fault.to_json()).encode()[:MAX_ERROR_BYTES]
    os.write(OUT_FD, ERROR + U32.pack(len(body)) + body)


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
    step_bytes = 1 + 8 * k * nf
    try:
        cls, lines = load(header["code"], params)
        steps = [c.step for c in build(cls, params, lines)]
    except Fault as fault:
        send_error(fault)
        return
    os.write(OUT_FD, READY)
    unpack = struct.Struct(f"<{k * nf}d").unpack_from
    pack = struct.Struct(f"<{k}d").pack
    out = [0.0] * k
    while True:
        msg = read_exactly(IN_FD, step_bytes)
        if msg is None:
            return
        if msg[:1] == RESET:
            try:
                steps = [c.step for c in build(cls, params, lines)]
            except Fault as fault:
                send_error(fault)
                return
            os.write(OUT_FD, READY)
            continue
        row = unpack(msg, 1)
        for i in range(k):
            t, r, th, tach, vel, f = row[i * nf:(i + 1) * nf]
            try:
                u = steps[i](t, Measurements(t, r, th, tach, vel, f))
            except BaseException as exc:  # SystemExit too: the student is told, not the parent left guessing
                tb, line = student_traceback(exc, lines)
                send_error(Fault("exception", f"step() raised {type(exc).__name__} at t = {t:.4f} s "
                                              f"(scenario {i}): {exc}", line, tb))
                return
            try:
                out[i] = u if type(u) is float else as_volts(u, i, t)
            except Fault as fault:
                send_error(fault)
                return
        os.write(OUT_FD, VOLTS + pack(*out))


if __name__ == "__main__":
    # argv: the protocol's two fds and the directories that hold numpy (put first on sys.path).
    IN_FD, OUT_FD = int(sys.argv[1]), int(sys.argv[2])
    sys.path[:0] = json.loads(sys.argv[3])
    os.set_blocking(IN_FD, False)
    del sys.argv[1:]
    serve()
