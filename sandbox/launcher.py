"""Starting one sandboxed interpreter: bubblewrap as an unprivileged host uid, with limits and a watchdog.

The chain (``../shared/notes/sandbox.md`` has what each part was measured
to stop):

``env -i`` (bwrap's own environment is empty: ``/proc/1/environ`` inside
shows nothing of ours) → ``setpriv`` to a host uid of its own per
concurrent slot (``RLIMIT_NPROC`` counts a uid's processes system-wide, and
uid 0 ignores it) → ``prlimit`` (address space, CPU seconds, processes,
file size, open files, no core) → ``bwrap`` with every namespace unshared
(no network at all), capabilities dropped, read-only ``/usr``,
``/etc/alternatives`` (numpy's BLAS) and numpy's site-packages, a private
size-capped tmpfs ``/tmp`` as the only writable place, ``--as-pid-1`` and
``--die-with-parent``. The parent keeps a wall-clock watchdog that kills the
process group, and after every run kills whatever still runs as the slot's
uid.
"""

from __future__ import annotations

import fcntl
import importlib.util
import inspect
import json
import mmap
import os
import shutil
import signal
import stat
import subprocess
import sys
import tempfile
import threading
from dataclasses import dataclass, field
from pathlib import Path

from . import _child
from .errors import SandboxBusy, SandboxUnavailable

MIB = 1024 * 1024
#: How long a runner may take to exit once its input is closed.
EXIT_GRACE_S = 2.0


@dataclass(frozen=True)
class Limits:
    """What one sandboxed process may use."""

    address_space_bytes: int = 768 * MIB
    cpu_s: int = 60
    #: The interpreter alone is one process; a few more let a student's mistake fail readably, not silently.
    processes: int = 8
    file_bytes: int = 4 * MIB
    open_files: int = 64
    tmpfs_bytes: int = 16 * MIB
    #: Loading the code (its imports, numpy's among them) and building every scenario's controller.
    start_s: float = 20.0
    #: One message (K scenarios' steps) answered within this, or the controller is killed.
    step_s: float = 1.0
    #: Whole run, wall clock; 0: twice the CPU budget plus the start allowance.
    wall_s: float = 0.0
    #: The code's own time answering ``step()`` over the run, the machine's waits for a CPU left out; 0: none
    #: but the wall clock. A ``step()`` that sleeps spends it without spending CPU.
    answer_s: float = 0.0
    #: The student's stdout and stderr kept (the rest is counted, not kept).
    output_bytes: int = 16 * 1024

    @property
    def wall_limit_s(self) -> float:
        return self.wall_s or 2.0 * self.cpu_s + self.start_s


@dataclass(frozen=True)
class SandboxConfig:
    """Where the sandbox's interpreter and numpy come from, and which host uids it runs as."""

    python: str
    #: Directories put first on the sandboxed interpreter's ``sys.path`` (bound read-only at /sandbox/libN).
    python_path: tuple[str, ...] = ()
    #: Extra trees bound read-only at the same path (the interpreter's prefix when it is outside /usr).
    ro_binds: tuple[str, ...] = ()
    uid_base: int = 60000
    #: Concurrent sandboxes (grading jobs and the bench's loaded controllers share them), one host uid each.
    slots: int = 256
    lock_dir: str = field(default_factory=lambda: os.path.join(tempfile.gettempdir(), "dynolab-sandbox-slots"))
    bwrap: str = "bwrap"
    #: Each side watches the shared page for the other's answer before sleeping on its pipe (x86 only: see
    #: ``_child``); off, every message rings the other side's doorbell.
    watch: bool = _child.WATCH
    #: How long a launch waits for a free slot before :class:`SandboxBusy` (a grading job can wait its turn;
    #: a student at the bench is better told at once, or given a slot another holds idle).
    slot_wait_s: float = 30.0


def reachable_by_anyone(path: str) -> bool:
    """Whether an unprivileged uid can reach ``path``: every directory on the way searchable by others."""
    p = Path(path).resolve()
    for parent in [*reversed(p.parents), p]:
        try:
            mode = parent.stat().st_mode
        except OSError:
            return False
        if stat.S_ISDIR(mode) and not mode & stat.S_IXOTH:
            return False
    return p.exists() and bool(p.stat().st_mode & stat.S_IROTH)


def default_config() -> SandboxConfig:
    """This interpreter (or the system's of the same version, if ours sits where no other uid may look) and
    the numpy it imports."""
    spec = importlib.util.find_spec("numpy")
    if spec is None or spec.origin is None:
        raise SandboxUnavailable("numpy is not installed for the server's Python")
    numpy_dir = str(Path(spec.origin).resolve().parent.parent)
    if not reachable_by_anyone(numpy_dir):
        numpy_dir = shared_numpy(Path(numpy_dir))
    ours = str(Path(sys.executable).resolve())
    version = f"python{sys.version_info.major}.{sys.version_info.minor}"
    binds: tuple[str, ...] = ()
    if reachable_by_anyone(ours):
        python = ours
        prefix = str(Path(sys.base_prefix).resolve())
        if not prefix.startswith("/usr/"):
            binds = (prefix,)
    elif reachable_by_anyone(f"/usr/bin/{version}"):
        python = f"/usr/bin/{version}"  # same minor version: numpy's compiled parts load in it
    else:
        raise SandboxUnavailable(f"the server's {version} ({ours}) is not readable by an unprivileged uid, "
                                 f"and /usr/bin/{version} does not exist")
    return SandboxConfig(python=python, python_path=(numpy_dir,), ro_binds=binds)


#: Where a copy of numpy goes when the server's own is where no other uid may look (a checkout under /root).
SHARED_LIB_ROOT = Path("/var/cache/dynolab/sandbox")


def shared_numpy(site: Path, root: Path = SHARED_LIB_ROOT) -> str:
    """A root-owned, world-readable copy of ``site``'s numpy (and its bundled libraries), made once per version.

    The sandboxed interpreter runs as a uid of its own, which cannot pass a 0700 directory on the way to the
    server's site-packages; bind-mounting needs the path reachable by that uid too. The copy is made in a
    private temporary directory and renamed into place, under a root-owned directory nobody else may write,
    so no other user can put a numpy of their own there.
    """
    if os.geteuid() != 0:
        raise SandboxUnavailable(f"numpy's directory {site} is not readable by an unprivileged uid, and only "
                                 f"root may make a shared copy")
    dist = next(site.glob("numpy-*.dist-info"), None)
    target = root / (dist.name.removesuffix(".dist-info") if dist else "numpy")
    if not root.exists():
        root.mkdir(parents=True, exist_ok=True)
        root.chmod(0o755)
    for d in (root.parent, root):
        st = d.stat()
        if st.st_uid != 0 or st.st_mode & (stat.S_IWGRP | stat.S_IWOTH):
            raise SandboxUnavailable(f"{d} must be owned by root and writable by nobody else, for a copy of numpy")
    if not reachable_by_anyone(str(root)):
        raise SandboxUnavailable(f"{root} is not reachable by an unprivileged uid, for a copy of numpy")
    if not target.exists():
        tmp = Path(tempfile.mkdtemp(prefix=".numpy-", dir=root))
        try:
            for name in ("numpy", "numpy.libs"):
                if (site / name).exists():
                    shutil.copytree(site / name, tmp / name, symlinks=True)
            for path in [tmp, *tmp.rglob("*")]:
                if not path.is_symlink():
                    path.chmod(0o755 if path.is_dir() else 0o644 | (path.stat().st_mode & 0o111))
            tmp.rename(target)
        except OSError:
            shutil.rmtree(tmp, ignore_errors=True)
            if not target.exists():  # else another process made it meanwhile
                raise
    return str(target)


def child_source() -> str:
    """The runner, as the text the sandboxed interpreter is given with ``-c`` (no file of ours is bound in)."""
    return inspect.getsource(_child)


def inside_path(i: int) -> str:
    """Where the ``i``-th ``python_path`` directory appears in the sandbox (not its host path: that says nothing)."""
    return f"/sandbox/lib{i}"


def command(config: SandboxConfig, limits: Limits, uid: int, fds: tuple[int, int, int]) -> list[str]:
    binds: list[str] = []
    for path in config.ro_binds:
        binds += ["--ro-bind", path, path]
    for i, path in enumerate(config.python_path):
        binds += ["--ro-bind", path, inside_path(i)]
    return [
        "env", "-i", "PATH=/usr/bin:/bin",
        "setpriv", f"--reuid={uid}", f"--regid={uid}", "--clear-groups", "--no-new-privs",
        "prlimit", f"--as={limits.address_space_bytes}", f"--cpu={limits.cpu_s}", f"--nproc={limits.processes}",
        f"--fsize={limits.file_bytes}", f"--nofile={limits.open_files}", "--core=0",
        config.bwrap, "--unshare-all", "--unshare-user", "--disable-userns", "--die-with-parent", "--new-session",
        "--cap-drop", "ALL",
        "--uid", "65534", "--gid", "65534", "--as-pid-1", "--hostname", "sandbox",
        "--ro-bind", "/usr", "/usr", "--symlink", "usr/lib", "/lib", "--symlink", "usr/lib64", "/lib64",
        "--symlink", "usr/bin", "/bin",
        "--ro-bind", "/etc/alternatives", "/etc/alternatives", *binds,
        "--proc", "/proc", "--dev", "/dev", "--size", str(limits.tmpfs_bytes), "--tmpfs", "/tmp",
        # bwrap's root and /dev are tmpfs of their own: read-only, so the size-capped /tmp is the one writable place.
        "--remount-ro", "/dev", "--remount-ro", "/", "--chdir", "/tmp",
        "--clearenv", "--setenv", "OPENBLAS_NUM_THREADS", "1", "--setenv", "HOME", "/tmp",
        "--", config.python, "-I", "-S", "-B", "-u", "-c", child_source(), *(str(fd) for fd in fds),
        json.dumps([inside_path(i) for i in range(len(config.python_path))]),
    ]


class Slot:
    """One concurrent sandbox: its own host uid, held by an exclusive lock on its file (across processes)."""

    def __init__(self, config: SandboxConfig, index: int, fd: int):
        self.index, self.uid, self._fd = index, config.uid_base + index, fd

    def release(self) -> None:
        kill_uid(self.uid)
        os.close(self._fd)


def _lock_dir(config: SandboxConfig) -> str:
    os.makedirs(config.lock_dir, mode=0o700, exist_ok=True)
    st = os.stat(config.lock_dir)
    if st.st_uid != os.geteuid() or st.st_mode & 0o022:
        raise SandboxUnavailable(f"the slot lock directory {config.lock_dir} is not ours alone")
    return config.lock_dir


def take_slot(config: SandboxConfig, wait_s: float = 30.0) -> Slot:
    """A free slot; waits for one up to ``wait_s`` (every slot busy is load, not a fault)."""
    directory = _lock_dir(config)
    deadline = _now() + wait_s
    while True:
        for i in range(config.slots):
            fd = os.open(os.path.join(directory, f"slot-{i}.lock"), os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o600)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(fd)
                continue
            slot = Slot(config, i, fd)
            kill_uid(slot.uid)  # left by a server that died mid-run
            return slot
        if _now() > deadline:
            raise SandboxBusy(config.slots, wait_s)
        threading.Event().wait(0.05)


def _now() -> float:
    import time

    return time.monotonic()


def processes_of(uid: int) -> list[int]:
    pids = []
    for name in os.listdir("/proc"):
        if name.isdigit():
            try:
                if os.stat(f"/proc/{name}").st_uid == uid:
                    pids.append(int(name))
            except OSError:
                pass
    return pids


def kill_uid(uid: int) -> None:
    """SIGKILL every process of a slot's uid (no one else runs as it)."""
    for pid in processes_of(uid):
        try:
            os.kill(pid, signal.SIGKILL)
        except OSError:
            pass


def check_host(config: SandboxConfig) -> None:
    """Refuse, with the reason, where the sandbox cannot be built."""
    if shutil.which(config.bwrap) is None:
        raise SandboxUnavailable("bubblewrap (bwrap) is not installed: apt-get install bubblewrap")
    if os.geteuid() != 0:
        raise SandboxUnavailable("the server must run as root to start student code as an unprivileged uid of "
                                 "its own (setpriv)")
    for tool in ("setpriv", "prlimit", "env"):
        if shutil.which(tool) is None:
            raise SandboxUnavailable(f"{tool} (util-linux) is not installed")


@dataclass
class Launched:
    proc: subprocess.Popen
    to_child: int
    from_child: int
    #: The memory shared with the runner (the protocol's per-period messages).
    shared: mmap.mmap
    slot: Slot
    output: OutputTail
    watchdog: threading.Timer
    killed_by: str = ""


def shared_memory(size: int) -> tuple[int, mmap.mmap]:
    """An anonymous file of ``size`` bytes (its fd, for the runner) and our mapping of it. Sealed at that
    size: a runner that shrank it would make our next read of it a SIGBUS in the server."""
    fd = os.memfd_create("dynolab-sandbox", os.MFD_CLOEXEC | os.MFD_ALLOW_SEALING)
    try:
        os.ftruncate(fd, size)
        fcntl.fcntl(fd, fcntl.F_ADD_SEALS, fcntl.F_SEAL_SHRINK | fcntl.F_SEAL_GROW | fcntl.F_SEAL_SEAL)
        return fd, mmap.mmap(fd, size)
    except BaseException:
        os.close(fd)
        raise


class OutputTail:
    """Drains the student's stdout+stderr pipe (a full pipe would block them), keeping the first ``cap`` bytes."""

    def __init__(self, fd: int, cap: int):
        self.kept = bytearray()
        self.dropped = 0
        self._fd, self._cap = fd, cap
        self._thread = threading.Thread(target=self._drain, name="sandbox-output", daemon=True)
        self._thread.start()

    def _drain(self) -> None:
        try:
            while chunk := os.read(self._fd, 65536):
                room = self._cap - len(self.kept)
                if room > 0:
                    self.kept += chunk[:room]
                self.dropped += max(0, len(chunk) - max(room, 0))
        except OSError:
            pass
        finally:
            os.close(self._fd)

    def text(self, wait_s: float = 1.0) -> str:
        self._thread.join(wait_s)
        out = self.kept.decode("utf-8", errors="replace")
        if self.dropped:
            out += f"\n… {self.dropped} more bytes of output not kept"
        return out


def launch(config: SandboxConfig, limits: Limits, shared_bytes: int) -> Launched:
    """Start the runner in a fresh sandbox on a free slot, sharing ``shared_bytes`` of memory with it; the
    caller speaks the protocol and calls ``finish``."""
    check_host(config)
    slot = take_slot(config, config.slot_wait_s)
    to_r, to_w = os.pipe()
    from_r, from_w = os.pipe()
    out_r, out_w = os.pipe()
    shared_fd, shared = shared_memory(shared_bytes)
    for fd in (to_w, from_r, out_r):
        os.set_inheritable(fd, False)
    theirs = (to_r, from_w, shared_fd)
    try:
        proc = subprocess.Popen(command(config, limits, slot.uid, theirs), stdin=subprocess.DEVNULL,
                                stdout=out_w, stderr=out_w, pass_fds=theirs, start_new_session=True)
    except OSError as exc:
        for fd in (to_r, to_w, from_r, from_w, out_r, out_w, shared_fd):
            os.close(fd)
        shared.close()
        slot.release()
        raise SandboxUnavailable(f"the sandbox could not be started: {exc}") from None
    for fd in (to_r, from_w, out_w, shared_fd):
        os.close(fd)
    launched = Launched(proc, to_w, from_r, shared, slot, OutputTail(out_r, limits.output_bytes),
                        threading.Timer(limits.wall_limit_s, lambda: kill(launched, "wall")))
    launched.watchdog.daemon = True
    launched.watchdog.start()
    return launched


def children_of(pid: int) -> list[int]:
    out: list[int] = []
    try:
        for task in os.listdir(f"/proc/{pid}/task"):
            with open(f"/proc/{pid}/task/{task}/children") as f:
                out += [int(c) for c in f.read().split()]
    except OSError:
        pass
    return out


def queued_s(path: str) -> float:
    """Seconds the task of ``/proc/…/schedstat`` at ``path`` has been runnable but waiting for a CPU (0 where
    the kernel keeps no such figure, or the task is gone)."""
    try:
        with open(path, "rb") as f:
            return int(f.read().split()[1]) / 1e9
    except (OSError, IndexError, ValueError):
        return 0.0


def kill(launched: Launched, why: str) -> None:
    """Kill the sandbox's pid 1 (the kernel takes its whole namespace with it); bwrap, its parent, reaps it
    and exits, so nothing is left to the host's init. :func:`finish` kills the rest if bwrap does not."""
    if not launched.killed_by:
        launched.killed_by = why
    for pid in children_of(launched.proc.pid):
        try:
            os.kill(pid, signal.SIGKILL)
        except OSError:
            pass


def kill_all(launched: Launched) -> None:
    """The process group (bwrap; --die-with-parent takes its child) and anything else of the slot's uid."""
    try:
        os.killpg(launched.proc.pid, signal.SIGKILL)
    except OSError:
        pass
    kill_uid(launched.slot.uid)


def finish(launched: Launched) -> tuple[int, float]:
    """Close our ends, reap the sandbox, free its slot; (exit status, CPU seconds it used)."""
    launched.watchdog.cancel()
    for fd in (launched.to_child, launched.from_child):
        try:
            os.close(fd)
        except OSError:
            pass
    try:
        launched.shared.close()
    except BufferError:  # a view of it still held: the mapping goes when the last one does
        pass
    pid, cpu = launched.proc.pid, 0.0
    try:
        deadline = _now() + EXIT_GRACE_S
        while True:
            # EOF on its input ends the runner; one that ignores it is killed after the grace.
            done, status, usage = os.wait4(pid, os.WNOHANG)
            if done:
                break
            if _now() > deadline:
                kill(launched, "exit")
                kill_all(launched)
                done, status, usage = os.wait4(pid, 0)
                break
            threading.Event().wait(0.002)
        launched.proc.returncode = os.waitstatus_to_exitcode(status)
        cpu = usage.ru_utime + usage.ru_stime
    except ChildProcessError:
        pass
    launched.slot.release()
    return launched.proc.returncode if launched.proc.returncode is not None else -1, cpu
