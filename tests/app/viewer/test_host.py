"""The viewer host process: its line protocol, sharing refused where the servers live,
and it never outlives the app."""

import os
import signal
import socket
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import httpx
import msgspec
import numpy as np
import orjson
import pytest
import websockets.sync.client as wsc
from websockets.exceptions import InvalidStatus

from app.viewer import proxy
from app.viewer.host import RELAY_HEADER, SAMPLE_COLUMNS
from app.viewer.scene import about_x

ROOT = Path(__file__).resolve().parents[3]


def wait_until(predicate, timeout_s=10.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.05)
    return False


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # A zombie (exited, not yet reaped) is gone for our purpose.
    return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"


def port_closed(port):
    """Nothing listens on ``port`` any more (a live server refuses strangers too, so ask TCP)."""
    try:
        socket.create_connection(("127.0.0.1", port), timeout=2).close()
    except OSError:
        return True
    return False


class Host:
    def __init__(self):
        env = {**os.environ, "PYTHONPATH": str(ROOT)}
        self.proc = subprocess.Popen([sys.executable, "-m", "app.viewer.host"], cwd=ROOT, env=env,
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE)
        self.rid = 0

    def send(self, **message):
        self.proc.stdin.write(orjson.dumps(message) + b"\n")
        self.proc.stdin.flush()

    def ask(self, **message):
        self.rid += 1
        self.send(rid=self.rid, **message)
        reply = orjson.loads(self.proc.stdout.readline())
        assert reply["rid"] == self.rid
        return reply


@pytest.fixture
def host():
    h = Host()
    yield h
    h.proc.kill()
    h.proc.wait()
    for f in (h.proc.stdin, h.proc.stdout):
        if not f.closed:
            f.close()


def row(**values):
    return [values.get(k) for k in SAMPLE_COLUMNS]


def test_protocol_open_pose_configure_close(host):
    reply = host.ask(op="open", id="s1", label="s1", options={"rig": "fractional"}, sample=row(t=0.0, theta=0.0))
    assert reply["ok"] and reply["port"] not in (0, 8080)
    port = reply["port"]
    assert host.ask(op="open", id="s1")["port"] == port  # one server per session
    assert host.ask(op="open", id="s2", options={"rig": "dynamic"})["port"] != port
    info = host.ask(op="info", id="s1")
    assert info["host"] == "127.0.0.1" and not info["tunnel_open"]
    host.send(op="samples", s={"s1": row(t=1.0, theta=0.5)})  # one-way: no reply line
    assert wait_until(lambda: np.allclose(host.ask(op="info", id="s1")["shaft_wxyz"], about_x(0.5)))
    assert host.ask(op="configure", id="s1", options={"rig": "fractional", "pendulum": True})["ok"]
    bad = host.ask(op="nope")
    assert not bad["ok"] and "nope" in bad["error"]
    assert host.ask(op="close", id="s1")["ok"]
    assert host.ask(op="info", id="s1")["port"] is None
    assert wait_until(lambda: port_closed(port))  # the server stopped


def test_share_url_request_opens_no_tunnel_in_the_host(host):
    reply = host.ask(op="open", id="s1")
    with wsc.connect(f"ws://127.0.0.1:{reply['port']}/", subprotocols=[proxy.SUBPROTOCOL], open_timeout=5,
                     max_size=None, additional_headers={RELAY_HEADER: reply["secret"]}) as ws:
        ws.recv(timeout=5)
        ws.send(msgspec.msgpack.encode({"type": "ShareUrlRequest"}))
        assert wait_until(lambda: host.ask(op="info", id="s1")["share_requests"] == 1)
    assert host.ask(op="info", id="s1")["tunnel_open"] is False


def _refused(port: int, headers: dict[str, str]) -> tuple[int, int]:
    """Status of a plain GET of viser's page and of a viser WebSocket handshake, as another local user would."""
    page = httpx.get(f"http://127.0.0.1:{port}/", headers=headers, timeout=5).status_code
    with pytest.raises(InvalidStatus) as refused:
        wsc.connect(f"ws://127.0.0.1:{port}/", subprotocols=[proxy.SUBPROTOCOL], open_timeout=5,
                    additional_headers=headers).close()
    return page, refused.value.response.status_code


def test_a_view_server_answers_only_its_own_secret(host):
    first = host.ask(op="open", id="s1")
    other = host.ask(op="open", id="s2")
    assert first["secret"] != other["secret"] and len(first["secret"]) >= 32
    port = first["port"]
    assert _refused(port, {}) == (403, 403)
    assert _refused(port, {RELAY_HEADER: "guess"}) == (403, 403)
    assert _refused(port, {RELAY_HEADER: other["secret"]}) == (403, 403)  # one server's secret opens no other
    with wsc.connect(f"ws://127.0.0.1:{port}/", subprotocols=[proxy.SUBPROTOCOL], open_timeout=5,
                     max_size=None, additional_headers={RELAY_HEADER: first["secret"]}) as ws:
        assert ws.recv(timeout=5)  # the scene


def test_host_exits_on_eof(host):
    host.ask(op="open", id="s1")
    host.proc.stdin.close()
    assert host.proc.wait(timeout=5) == 0


def test_host_exits_when_the_app_is_killed(tmp_path):
    """An app killed with SIGKILL cannot clean up: the host sees EOF on stdin and exits."""
    app = textwrap.dedent("""
        import sys, time
        from app.viewer.hub import ViewerHub
        class S:
            id, rig = "s1", "fractional"
            def latest(self): return {"t": 0.0}
        hub = ViewerHub()
        viewer = hub.acquire_blocking(S())
        print(hub.link.pid, viewer.port, flush=True)
        time.sleep(60)
    """)
    proc = subprocess.Popen([sys.executable, "-c", app], cwd=ROOT, stdout=subprocess.PIPE,
                            env={**os.environ, "PYTHONPATH": str(ROOT)})
    try:
        host_pid, port = map(int, proc.stdout.readline().split())
        assert alive(host_pid)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        proc.stdout.close()
    assert wait_until(lambda: not alive(host_pid), 10), "the viewer host outlived the app"
