"""A delete is final: a PATCH racing it is answered 404 (never 500), and the
session does not come back after a restart (issue 9, item 9)."""

from __future__ import annotations

import asyncio

import httpx
import pytest

from .conftest import make_settings, start_server, stop_server

ROUNDS = 24
# An empty section still rebuilds the rig off the event loop: the window the delete used to slip into.
PATCHES = ({"setup": {}, "name": "racing"}, {"action": "reset"}, {"setup": {}, "action": "run"},
           {"name": "renamed"}, {"setup": {}})


@pytest.fixture(params=["sqlite", "postgres"])
def database_url(request):
    return request.getfixturevalue("postgres_url") if request.param == "postgres" else None


async def _race(api: str, headers: dict[str, str]) -> tuple[list[str], list[int], list[int]]:
    async with httpx.AsyncClient(base_url=api, headers=headers, timeout=30) as c:
        ids = []
        for _ in range(ROUNDS):
            r = await c.post("/sessions", json={"rig": "fractional"})
            assert r.status_code == 201, r.text
            ids.append(r.json()["id"])

        async def one(sid: str) -> list[httpx.Response]:
            patches = [c.patch(f"/sessions/{sid}", json=body) for body in PATCHES]
            # The delete goes out between the patches, so some land before it and some after.
            return await asyncio.gather(*patches[:2], c.delete(f"/sessions/{sid}"), *patches[2:])

        answers = await asyncio.gather(*(one(sid) for sid in ids))
        patch_codes = [r.status_code for rs in answers for r in rs if r.request.method == "PATCH"]
        delete_codes = [r.status_code for rs in answers for r in rs if r.request.method == "DELETE"]
        after = [(await c.patch(f"/sessions/{sid}", json={"name": "late"})).status_code for sid in ids]
        assert after == [404] * len(ids)
        return ids, patch_codes, delete_codes


def test_patch_racing_delete_is_404_and_the_delete_is_final(tmp_path, database_url):
    settings = make_settings(tmp_path, database_url, max_live_per_student=ROUNDS, max_sessions_per_student=ROUNDS)
    live, server, thread = start_server(settings)
    try:
        _, c = live.user_client()
        headers = dict(c.headers)
        ids, patch_codes, delete_codes = asyncio.run(_race(live.api, headers))
        assert delete_codes == [204] * ROUNDS
        assert set(patch_codes) <= {200, 404}, sorted(patch_codes)
        assert c.get("/sessions").json()["count"] == 0
        c.close()
    finally:
        stop_server(server, thread)
    assert not any((tmp_path / "recordings" / sid).exists() for sid in ids)
    live, server, thread = start_server(settings)
    try:
        with live.client() as c2:
            c2.headers.update(headers)
            assert c2.get("/sessions").json()["count"] == 0  # no deleted session came back
    finally:
        stop_server(server, thread)
