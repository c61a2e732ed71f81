"""View servers (in the viewer host process): localhost only, sharing refused, posed only
while watched, stopped when idle, and a new host after a crash."""

import os
import signal
import socket
import time

import msgspec
import numpy as np
import pytest
import viser
import websockets.sync.client as wsc
from websockets.exceptions import ConnectionClosed

from app.viewer import proxy
from app.viewer.host import RELAY_HEADER
from app.viewer.hub import ViewerHub
from app.viewer.scene import about_x


class FakeSession:
    def __init__(self, session_id="s1"):
        self.id = session_id
        self.rig = "fractional"
        self.sample = {"t": 0.0, "theta": 0.0, "loadcell_force": 0.0, "coil_current": 0.0}
        self.gone = False

    def latest(self):
        return dict(self.sample)


class Clock:
    def __init__(self):
        self.now = 100.0

    def __call__(self):
        return self.now


def wait_until(predicate, timeout_s=5.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.02)
    return False


@pytest.fixture
def clock():
    return Clock()


@pytest.fixture
def hub(clock):
    # A huge rate keeps the background pump out of the way: tests call tick().
    hub = ViewerHub(rate_hz=1e-3, linger_s=10.0, clock=clock, is_gone=lambda s: s.gone)
    yield hub
    hub.close()


def shaft(hub, session):
    return hub.info(session.id)["shaft_wxyz"]


def port_closed(port):
    """Nothing listens on ``port`` any more (a live server refuses strangers too, so ask TCP)."""
    try:
        socket.create_connection(("127.0.0.1", port), timeout=2).close()
    except OSError:
        return True
    return False


def drain(ws, quiet_s=0.5):
    while True:  # the scene as built, up to the end of viser's replay
        try:
            ws.recv(timeout=quiet_s)
        except TimeoutError:
            return


def connect(viewer, subprotocol=proxy.SUBPROTOCOL):
    """What the app's relay does: the server's subprotocol and its secret."""
    return wsc.connect(f"ws://127.0.0.1:{viewer.port}/", subprotocols=[subprotocol], open_timeout=5,
                       max_size=None, additional_headers={RELAY_HEADER: viewer.secret})


def test_server_listens_on_localhost_only_on_an_os_port(hub):
    viewer = hub.acquire_blocking(FakeSession())
    assert hub.info("s1")["host"] == "127.0.0.1"
    assert viewer.port not in (0, 8080) and hub.info("s1")["port"] == viewer.port
    assert hub.link.pid != os.getpid()  # the servers live in the host process


def test_one_server_per_session_shared_by_its_viewers(hub):
    a, b = FakeSession("a"), FakeSession("b")
    first = hub.acquire_blocking(a)
    assert hub.acquire_blocking(a) is first and first.connections == 2
    assert hub.acquire_blocking(b).port != first.port
    assert len(hub) == 2


def test_share_url_request_opens_no_tunnel(hub):
    viewer = hub.acquire_blocking(FakeSession())
    with connect(viewer) as ws:
        ws.recv(timeout=5)
        ws.send(msgspec.msgpack.encode({"type": "ShareUrlRequest"}))
        assert wait_until(lambda: hub.info("s1")["share_requests"] == 1)
    assert hub.info("s1")["tunnel_open"] is False


def test_wrong_subprotocol_is_refused(hub):
    viewer = hub.acquire_blocking(FakeSession())
    with connect(viewer, "viser-v0.0.1") as ws, pytest.raises(ConnectionClosed) as closed:
        while True:
            ws.recv(timeout=5)
    assert closed.value.rcvd.code == 1002


def test_poses_go_out_only_while_a_browser_watches(hub):
    session = FakeSession()
    viewer = hub.acquire_blocking(session)
    session.sample.update(t=1.0, theta=1.0)
    hub.tick()
    assert wait_until(lambda: np.allclose(shaft(hub, session), about_x(1.0)))
    hub.release(viewer)
    session.sample.update(t=2.0, theta=2.0)
    hub.tick()
    time.sleep(0.3)
    np.testing.assert_allclose(shaft(hub, session), about_x(1.0))  # nobody watching: no update


def test_a_stopped_rig_sends_no_poses(hub):
    session = FakeSession()
    viewer = hub.acquire_blocking(session)
    with connect(viewer) as ws:
        drain(ws)
        session.sample.update(t=1.0, theta=1.0)
        hub.tick()
        assert ws.recv(timeout=2)
        session.sample.update(theta=2.0)  # same t: the rig is stopped, nothing is sent to the host
        hub.tick()
        with pytest.raises(TimeoutError):
            ws.recv(timeout=0.5)


def test_idle_server_lingers_then_stops(hub, clock):
    session = FakeSession()
    viewer = hub.acquire_blocking(session)
    hub.release(viewer)
    clock.now += hub.linger_s / 2
    hub.tick()
    assert hub.get(session.id) is viewer
    clock.now += hub.linger_s
    hub.tick()
    assert hub.get(session.id) is None
    assert wait_until(lambda: port_closed(viewer.port))
    again = hub.acquire_blocking(session)
    assert again is not viewer


def test_deleted_session_stops_its_server(hub):
    session = FakeSession()
    hub.acquire_blocking(session)
    session.gone = True
    hub.tick()
    assert hub.get(session.id) is None
    assert wait_until(lambda: hub.info(session.id)["port"] is None)


def test_pump_runs_in_the_background():
    hub = ViewerHub(rate_hz=50.0)
    session = FakeSession()
    try:
        viewer = hub.acquire_blocking(session)
        with connect(viewer) as ws:
            ws.recv(timeout=5)
            session.sample.update(t=2.0, theta=0.5)
            assert wait_until(lambda: np.allclose(shaft(hub, session), about_x(0.5)))
        link = hub.link
    finally:
        hub.close()
    assert len(hub) == 0
    assert link.proc.returncode == 0  # stopped at shutdown


def test_subprotocol_is_the_installed_version():
    assert proxy.SUBPROTOCOL == f"viser-v{viser.__version__}" == "viser-v1.1.1"
    assert proxy.client_html().startswith(b"<!DOCTYPE html>") or b"<html" in proxy.client_html()[:200]


def test_an_unchanged_pose_sends_no_frame(hub):
    session = FakeSession()
    viewer = hub.acquire_blocking(session)
    with connect(viewer) as ws:
        drain(ws)
        session.sample.update(t=1.0, theta=1.0)
        hub.tick()
        assert ws.recv(timeout=2)  # a visible turn is one frame
        # The rig runs (t moves) but nothing moved visibly: no frame at all.
        session.sample.update(t=2.0, theta=1.0 + 2e-4, loadcell_force=0.02)
        hub.tick()
        with pytest.raises(TimeoutError):
            ws.recv(timeout=0.5)


def test_a_crashed_host_is_restarted_by_the_next_viewer(hub):
    session = FakeSession()
    viewer = hub.acquire_blocking(session)
    old = hub.link
    os.kill(old.pid, signal.SIGKILL)
    assert wait_until(lambda: hub.get(session.id) is None)  # its views went with it
    assert not viewer.host_alive
    hub.release(viewer)  # the relay's release after the crash is harmless
    again = hub.acquire_blocking(session)
    assert hub.link is not old and hub.link.pid != old.pid
    with connect(again) as ws:
        assert ws.recv(timeout=5)
