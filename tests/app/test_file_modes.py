"""The data directory is 0700 and every file in it 0600, whatever the umask; CSRF tokens are stored hashed
(issue 9, item 13). Before: the database and recordings were 0644 (``samples.f64`` made by ``touch()``)."""

from __future__ import annotations

import os
import stat
from pathlib import Path

import pytest
from sqlalchemy import select

from app import security
from app.models import AuthToken


def _modes(root: Path) -> dict[str, int]:
    out = {".": stat.S_IMODE(root.stat().st_mode)}
    for path in root.rglob("*"):
        out[str(path.relative_to(root))] = stat.S_IMODE(path.stat().st_mode)
    return out


@pytest.mark.parametrize("umask", [0o000, 0o022])
def test_every_file_is_private_whatever_the_umask(tmp_path, umask, start_live, make_settings, wait_for):
    data = tmp_path / "data"
    data.mkdir(mode=0o755)  # an existing, open directory is closed too
    old = os.umask(umask)
    try:
        live = start_live(make_settings(data, demo=True))
        _, c = live.user_client()
        with c:
            sid = c.post("/sessions", json={"rig": "fractional", "run": True, "recording": True}).json()["id"]
            live_dir = live.settings.recordings_dir / sid
            assert c.get(f"/sessions/{sid}/latest").status_code == 200
            wait_for(lambda: c.get(f"/sessions/{sid}").json()["recorded_samples"] > 0)  # a sample is on disk
            c.patch(f"/sessions/{sid}", json={"action": "stop"})
    finally:
        os.umask(old)
    modes = _modes(data)
    assert {"dynolab.sqlite3", "secret_key", "demo-accounts.txt", f"recordings/{sid}/samples.f64",
            f"recordings/{sid}/header.json", f"recordings/{sid}/events.jsonl",
            f"recordings/{sid}/stretches.jsonl"} <= set(modes), sorted(modes)
    assert any(p.endswith("-wal") for p in modes)  # SQLite's own files are checked too
    assert (live_dir / "samples.f64").stat().st_size > 0
    wrong = {p: oct(m) for p, m in modes.items()
             if m != (0o700 if (data / p).is_dir() else 0o600)}
    assert not wrong, wrong


def test_csrf_tokens_are_stored_hashed(sqlite_server):
    name = sqlite_server.add_user("csrfhash")
    with sqlite_server.client() as c:
        r = c.post("/auth/login", json={"username": name, "password": sqlite_server.password})
        csrf = r.json()["csrf_token"]
        session_token = c.cookies.get(security.SESSION_COOKIE)
        assert c.post("/sessions", json={"rig": "fractional"}, headers={"X-CSRF-Token": csrf}).status_code == 201
    secret = sqlite_server.settings.secret_key.get_secret_value()
    with sqlite_server.app.state.db.session() as db:
        row = db.scalar(select(AuthToken).where(AuthToken.token_hash == security.digest(secret, session_token)))
        assert row is not None and row.csrf_hash == security.digest(secret, csrf) != csrf
        columns = [c.name for c in AuthToken.__table__.columns]
        stored = [str(getattr(row, col)) for col in columns]
    assert csrf not in stored and session_token not in stored
    # A copy of the database's hash is no CSRF token.
    with sqlite_server.client() as c:
        c.post("/auth/login", json={"username": name, "password": sqlite_server.password})
        assert c.post("/sessions", json={"rig": "fractional"},
                      headers={"X-CSRF-Token": row.csrf_hash}).status_code == 403
