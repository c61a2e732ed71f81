"""The firmware emulator served like a board: on a pseudo-terminal or a TCP port on 127.0.0.1.

The server reaches it exactly as it reaches a board, with pyserial: the pty's
path (a stable symlink that follows the pty across a "pulled cable"), or
``socket://127.0.0.1:PORT``. ``dynolab rig emulate`` runs :func:`main`; tests
start :class:`EmulatorProcess` and inject faults through it:

``crc_errors`` (0–1)  the fraction of frames sent with a wrong CRC
``garbage`` (0–1)     the fraction of frames followed by a burst of random bytes
``silent`` (bool)     the board hangs: it answers nothing; its independent watchdog
                      turns the outputs off; clearing it reboots the board (idle,
                      unconfigured)
``wrong_version``     HELLO is answered with another protocol version
``pull_cable(s)``     close the pty / the TCP connection now; plug back in after s
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import select
import signal
import socket
import sys
import tempfile
import time
import tty
from dataclasses import dataclass, replace
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

import numpy as np

from . import protocol as P
from .firmware import FREE_RUNNING_GRACE_S, Firmware

#: At most this long between looks at the control channel and the watchdog (s).
_IDLE_WAIT_S = 0.02
#: Ticks the emulator may fall behind its clock before it skips ahead (and counts an overrun).
_MAX_BEHIND = 5


@dataclass
class Faults:
    crc_errors: float = 0.0
    garbage: float = 0.0
    silent: bool = False
    wrong_version: bool = False


class _Pty:
    """A pseudo-terminal in raw mode, reached through a symlink that survives re-plugging."""

    def __init__(self) -> None:
        self.dir = Path(tempfile.mkdtemp(prefix="dynolab-rig-"))
        self.address = str(self.dir / "board")
        self.fd: int | None = None
        self._slave: int | None = None
        self.plug()

    def plug(self) -> None:
        master, slave = os.openpty()
        tty.setraw(slave)
        os.set_blocking(master, False)
        link = self.dir / "board.new"
        link.unlink(missing_ok=True)
        link.symlink_to(os.ttyname(slave))
        os.replace(link, self.address)
        # The emulator keeps the slave open too, so the master reads no EIO while no server has it open.
        self.fd, self._slave = master, slave

    def unplug(self) -> None:
        for fd in (self.fd, self._slave):
            if fd is not None:
                os.close(fd)
        self.fd = self._slave = None

    def readables(self) -> list[Any]:
        return [self.fd] if self.fd is not None else []

    def on_readable(self, obj: Any) -> bytes:
        try:
            return os.read(self.fd, 65536) if self.fd is not None else b""
        except BlockingIOError:
            return b""

    def write(self, data: bytes) -> None:
        if self.fd is None:
            return
        try:
            os.write(self.fd, data)
        except BlockingIOError:  # nobody reads the other end: a UART transmits into the void
            pass

    def close(self) -> None:
        self.unplug()
        Path(self.address).unlink(missing_ok=True)
        self.dir.rmdir()


class _Tcp:
    """One client at a time on 127.0.0.1; a second one is refused (one owner per board)."""

    def __init__(self, port: int) -> None:
        self.listener = socket.create_server(("127.0.0.1", port))
        self.address = f"socket://127.0.0.1:{self.listener.getsockname()[1]}"
        self.client: socket.socket | None = None
        self.plugged = True

    def plug(self) -> None:
        self.plugged = True

    def unplug(self) -> None:
        if self.client is not None:
            self.client.close()
        self.client = None
        self.plugged = False

    def readables(self) -> list[Any]:
        return [self.listener] + ([self.client] if self.client is not None else [])

    def on_readable(self, obj: Any) -> bytes:
        if obj is self.listener:
            conn, _ = self.listener.accept()
            if self.client is not None or not self.plugged:
                conn.close()
            else:
                conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                conn.setblocking(False)
                self.client = conn
            return b""
        try:
            data = obj.recv(65536)
        except (BlockingIOError, ConnectionResetError):
            data = b""
        if not data and obj is self.client:
            self.client.close()
            self.client = None
        return data

    def write(self, data: bytes) -> None:
        if self.client is None:
            return
        try:
            self.client.sendall(data)
        except OSError:
            self.client.close()
            self.client = None

    def close(self) -> None:
        self.unplug()
        self.listener.close()


class BoardEmulator:
    """The firmware behind a transport; :meth:`serve` runs until told to stop."""

    def __init__(self, transport: str = "tcp", port: int = 0, seed: int = 0, free_running: bool = False,
                 control: Connection | None = None, rt_priority: int = 0):
        if rt_priority and not free_running:  # a microcontroller keeps its clock; SCHED_FIFO comes closest
            try:
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(rt_priority))
            except (PermissionError, OSError):
                pass
        self.firmware = Firmware(seed=seed, free_running=free_running)
        self.firmware.warm_up()
        self.link: _Pty | _Tcp = _Pty() if transport == "pty" else _Tcp(port)
        self.address = self.link.address
        self.faults = Faults()
        self.control = control
        self.reader = P.FrameReader()
        self.noise = np.random.default_rng(seed + 1)
        self.replug_at: float | None = None
        self.overruns = 0
        self.frames_sent = 0
        self._stop = False
        self._clock0 = time.monotonic()

    def now(self) -> float:
        return time.monotonic() - self._clock0

    def serve(self) -> None:
        try:
            while not self._stop:
                self._once()
        finally:
            self.link.close()

    def _once(self) -> None:
        fw = self.firmware
        now = self.now()
        wait = _IDLE_WAIT_S
        if fw.state == "running":
            tick = fw.last_step_s + FREE_RUNNING_GRACE_S if fw.free_running else fw.next_tick_s()
            wait = min(wait, max(tick - now, 0.0))
        if fw.state == "running" and fw.config is not None:
            wait = min(wait, max(fw.last_command_s + fw.config.watchdog_ms * 1e-3 - now, 0.0) + 1e-4)
        if self.replug_at is not None:
            wait = min(wait, max(self.replug_at - now, 0.0))
        extra = [self.control] if self.control is not None else []
        ready, _, _ = select.select(self.link.readables() + extra, [], [], wait)
        for obj in ready:
            if obj is self.control:
                self._control()
            else:
                self._receive(self.link.on_readable(obj))
        now = self.now()
        if self.replug_at is not None and now >= self.replug_at:
            self.link.plug()
            self.replug_at = None
        if self.faults.silent:
            return
        self._send(fw.watchdog(now))
        if fw.state == "running" and not fw.free_running and now > fw.next_tick_s() + _MAX_BEHIND * fw.period_s():
            fw.started_at_s = now - (fw.sample + 1) * fw.period_s()  # skip ahead: one tick due now
            self.overruns += 1
        while fw.due(now):
            self._send(fw.tick(now))

    def _receive(self, data: bytes) -> None:
        if not data or self.faults.silent:
            return
        errors = self.reader.crc_errors + self.reader.bad_frames
        messages = self.reader.feed(data)
        if self.reader.crc_errors + self.reader.bad_frames != errors:
            self.firmware.bad_frame = True
        now = self.now()
        for msg in messages:
            replies = self.firmware.handle(msg, now)
            if self.faults.wrong_version:
                replies = [replace(r, version=r.version + 1) if isinstance(r, P.Capabilities) else r for r in replies]
            self._send(replies)

    def _send(self, messages: list[P.Message]) -> None:
        if not messages:
            return
        out = bytearray()
        for msg in messages:
            body = msg.pack()
            if self.faults.crc_errors and self.noise.random() < self.faults.crc_errors:
                out += P.frame(body, crc_xor=0xA5A5)
            else:
                out += P.frame(body)
            if self.faults.garbage and self.noise.random() < self.faults.garbage:
                out += self.noise.integers(0, 256, int(self.noise.integers(4, 40))).astype(np.uint8).tobytes()
        self.frames_sent += len(messages)
        self.link.write(bytes(out))

    def _control(self) -> None:
        assert self.control is not None
        try:
            request = self.control.recv()
        except EOFError:
            self._stop = True
            return
        name, *args = request
        if name == "set":
            field_name, value = args
            if field_name == "silent":
                self._hang(bool(value))
            setattr(self.faults, field_name, value)
            self.control.send(True)
        elif name == "pull_cable":
            self.link.unplug()
            self.reader = P.FrameReader()
            self.replug_at = self.now() + float(args[0])
            self.control.send(True)
        elif name == "outputs":
            self.control.send({**self.firmware.outputs(), "overruns": self.overruns, "frames_sent": self.frames_sent,
                               "bad_frames_received": self.reader.crc_errors + self.reader.bad_frames})
        elif name == "stop":
            self._stop = True
            self.control.send(True)

    def _hang(self, silent: bool) -> None:
        fw = self.firmware
        if silent and not self.faults.silent:
            # The MCU's independent watchdog resets it: outputs off, nothing answers.
            fw._trip(P.ST_WATCHDOG, self.now())
        elif not silent and self.faults.silent:  # rebooted: idle, unconfigured, the shaft as it was
            fw.state, fw.latched, fw.config, fw.held = "idle", 0, None, (0, 0)
            self.reader = P.FrameReader()


def _serve_process(transport: str, port: int, seed: int, free_running: bool, control: Connection,
                   rt_priority: int) -> None:
    emulator = BoardEmulator(transport, port, seed, free_running, control, rt_priority)
    control.send(emulator.address)
    emulator.serve()


class EmulatorProcess:
    """An emulator in its own process (its own interpreter: it competes with the server as a board would not,
    but shares no lock with it), with the fault switches and an inspection channel."""

    def __init__(self, transport: str = "tcp", seed: int = 0, free_running: bool = False, port: int = 0,
                 rt_priority: int = 0):
        ctx = mp.get_context("spawn")
        self._conn, child = ctx.Pipe()
        self.process = ctx.Process(target=_serve_process, args=(transport, port, seed, free_running, child,
                                                                rt_priority),
                                   daemon=True, name="dynolab-rig-emulator")
        self.process.start()
        child.close()
        if not self._conn.poll(60.0):
            self.process.kill()
            raise RuntimeError("the emulator did not start within 60 s")
        self.address: str = self._conn.recv()

    def _ask(self, *request: Any) -> Any:
        self._conn.send(request)
        if not self._conn.poll(10.0):
            raise RuntimeError(f"the emulator did not answer {request[0]!r}")
        return self._conn.recv()

    def inject(self, fault: str, value: float | bool) -> None:
        if fault not in Faults.__dataclass_fields__:
            raise ValueError(f"unknown fault {fault!r}; one of {', '.join(Faults.__dataclass_fields__)}")
        self._ask("set", fault, value)

    def pull_cable(self, replug_after_s: float = 0.2) -> None:
        self._ask("pull_cable", replug_after_s)

    def outputs(self) -> dict[str, Any]:
        """The board's state and what it drives now: state, latched, motor_v, brake_coil_v, sample, late, …"""
        result: dict[str, Any] = self._ask("outputs")
        return result

    def stop(self) -> None:
        if self.process.is_alive():
            try:
                self._ask("stop")
            except (RuntimeError, OSError, EOFError):
                pass
            self.process.join(5.0)
            if self.process.is_alive():
                self.process.kill()
        self._conn.close()

    def __enter__(self) -> EmulatorProcess:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="dynolab rig emulate",
                                     description="Run the rig board's firmware emulator (127.0.0.1 only).")
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--pty", action="store_true", help="serve on a pseudo-terminal (the default is TCP)")
    where.add_argument("--port", type=int, default=0, help="TCP port on 127.0.0.1 (0: any free port)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the sensor noise")
    parser.add_argument("--free-running", action="store_true",
                        help="test mode: a period ends when its command arrives, not on the clock")
    parser.add_argument("--rt-priority", type=int, default=0,
                        help="SCHED_FIFO priority for the emulator's clock (needs CAP_SYS_NICE; 0: normal)")
    args = parser.parse_args(argv)
    emulator = BoardEmulator("pty" if args.pty else "tcp", args.port, args.seed, args.free_running,
                             rt_priority=args.rt_priority)
    print(f"rig board emulator: connect to {emulator.address}", flush=True)
    # Ctrl-C and a supervisor's SIGTERM both end it. Python leaves SIGINT ignored when its parent ignored it
    # (a test runner's worker, nohup, a shell's background job), and then Ctrl-C would never reach serve().
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, signal.default_int_handler)
    try:
        emulator.serve()
    except KeyboardInterrupt:
        pass
    return 0


if __name__ == "__main__":
    sys.exit(main())
