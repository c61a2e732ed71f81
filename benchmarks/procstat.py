"""A `dynolab serve` on loopback for the benchmarks, and what they read of it: its CPU seconds and RSS."""

from __future__ import annotations

import contextlib
import os
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import IO

import httpx

ROOT = Path(__file__).resolve().parents[1]

HZ = os.sysconf("SC_CLK_TCK")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def proc_cpu_s(pid: int) -> float:
    """User + system CPU seconds of process ``pid`` (from /proc, so another process can be measured)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / HZ


def children_cpu_s(pid: int) -> float:
    """CPU of ``pid``'s running child processes (the viewer host), which :func:`proc_cpu_s` misses."""
    total = 0.0
    for task in Path(f"/proc/{pid}/task").iterdir():
        for child in (task / "children").read_text().split():
            with contextlib.suppress(OSError):
                total += proc_cpu_s(int(child))
    return total


def proc_rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def launch_server(data_dir: Path, env: dict[str, str]) -> tuple[subprocess.Popen, int, IO[str]]:
    """``dynolab serve`` on a free loopback port with its own data directory; returns once it answers."""
    port = free_port()
    full = {k: v for k, v in os.environ.items() if not k.startswith("DYNOLAB_") or k == "DYNOLAB_NUMBA_CACHE"}
    full.update({"DYNOLAB_DATA_DIR": str(data_dir), "DYNOLAB_DEMO": "0", **env})
    log = open(data_dir / "serve.log", "w")
    proc = subprocess.Popen([sys.executable, "-m", "app.cli", "serve", "--port", str(port), "--log-level", "warning"],
                            cwd=ROOT, env=full, stdout=log, stderr=subprocess.STDOUT)
    deadline = time.monotonic() + 120
    while True:
        with contextlib.suppress(httpx.HTTPError):
            if httpx.get(f"http://127.0.0.1:{port}/api/v1/auth/me", timeout=1).status_code == 401:
                return proc, port, log
        if proc.poll() is not None or time.monotonic() > deadline:
            raise RuntimeError("server did not start; see " + log.name)
        time.sleep(0.1)
