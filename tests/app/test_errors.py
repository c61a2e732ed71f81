"""One JSON error envelope for every error: {"error": {"code", "message", "field"}}."""

from __future__ import annotations

import pytest


def _envelope(r, status: int) -> dict:
    assert r.status_code == status, r.text
    assert r.headers["content-type"].startswith("application/json")
    body = r.json()
    assert set(body) == {"error"}
    assert set(body["error"]) == {"code", "message", "field"}
    assert isinstance(body["error"]["code"], str) and body["error"]["message"]
    assert "Traceback" not in r.text
    return body["error"]


@pytest.fixture(scope="module")
def student(sqlite_server):
    name, c = sqlite_server.user_client()
    yield c
    c.close()


def test_unknown_routes_and_methods(sqlite_server, student):
    _envelope(student.get("/no/such/route"), 404)
    with sqlite_server.client() as anon:
        assert _envelope(anon.get(sqlite_server.base_url + "/nothing-here"), 404)["code"] == "not_found"
    assert _envelope(student.put("/sessions"), 405)["code"] == "method_not_allowed"


def test_a_method_a_path_does_not_take_is_a_405_naming_every_method_it_does(student):
    # Two routes share /sessions (GET lists, POST creates): Starlette's own 405 named only the first's.
    for method in ("PUT", "OPTIONS"):
        r = student.request(method, "/sessions")
        assert _envelope(r, 405)["code"] == "method_not_allowed"
        assert r.headers["allow"] == "GET, POST"
    r = student.request("OPTIONS", "/sessions/no-such-session")
    assert r.status_code == 405 and r.headers["allow"] == "DELETE, GET, PATCH"


def test_every_error_status_the_api_answers_is_in_the_document_of_every_operation(sqlite_server):
    with sqlite_server.client() as anon:
        spec = anon.get(sqlite_server.base_url + "/openapi.json").json()
    statuses = {"400", "401", "403", "404", "409", "413", "415", "422", "429", "503", "507"}
    for path, item in spec["paths"].items():
        for method, op in item.items():
            assert statuses <= set(op["responses"]), (method, path, statuses - set(op["responses"]))
            assert op["responses"]["422"]["content"]["application/json"]["schema"] == {
                "$ref": "#/components/schemas/ErrorEnvelope"}, (method, path)


def test_body_validation_names_the_field(student):
    err = _envelope(student.post("/sessions", json={"rig": "steam-engine"}), 422)
    assert err["field"] == "rig"
    err = _envelope(student.post("/sessions", json={}), 422)
    assert err["field"] == "rig"
    def create(setup):
        return _envelope(student.post("/sessions", json={"rig": "fractional", "setup": setup}), 422)

    assert create({"rig": {"sample_period_s": -1}})["field"] == "rig.sample_period_s"
    assert create({"controller": {"pid": {"kp": "big"}}})["field"] == "controller.pid.kp"
    err = create({"controller": {"pid": {"kpp": 1}}})
    assert err["field"] == "controller.pid.kpp" and "controller.pid.kp" in err["message"]
    assert create({"reference": {"kind": "sine", "amplitude": 1e300}})["field"] == "reference.amplitude"
    assert create({"controller": {"pid": {"u_min_v": 5, "u_max_v": -5}}})["field"] == "controller.pid.u_min_v"
    # Fine for sim, too fast for a live rig: the server's own limit, on the same path.
    assert create({"rig": {"sample_period_s": 1e-5}})["field"] == "rig.sample_period_s"


def test_malformed_json_and_nan(student):
    _envelope(student.post("/sessions", content=b"{not json", headers={"Content-Type": "application/json"}), 422)
    body = b'{"rig": "fractional", "setup": {"controller": {"pid": {"kp": NaN}}}}'
    err = _envelope(student.post("/sessions", content=body,
                                 headers={"Content-Type": "application/json"}), 422)
    assert err["field"] is not None


def test_auth_and_permission_errors(sqlite_server, student):
    with sqlite_server.client() as anon:
        assert _envelope(anon.get("/sessions"), 401)["code"] == "not_authenticated"
    assert _envelope(student.get("/users"), 403)["code"] == "forbidden"
    assert _envelope(student.get("/sessions/0123456789abcdef"), 404)["code"] == "not_found"


def test_unknown_patch_action(student):
    sid = student.post("/sessions", json={"rig": "fractional"}).json()["id"]
    err = _envelope(student.patch(f"/sessions/{sid}", json={"action": "explode"}), 422)
    assert err["field"] == "action"
    student.delete(f"/sessions/{sid}")


def test_every_route_documents_the_envelope_or_is_covered(sqlite_server):
    """The handlers are installed on the app itself, so every router, ours or not, gets them."""
    from fastapi.exceptions import RequestValidationError
    from starlette.exceptions import HTTPException

    from app.errors import AppError

    handlers = sqlite_server.app.exception_handlers
    for exc in (AppError, RequestValidationError, HTTPException, Exception):
        assert exc in handlers


def test_openapi_is_published_at_docs(sqlite_server):
    with sqlite_server.client() as anon:
        assert anon.get(sqlite_server.base_url + "/docs").status_code == 200
        spec = anon.get(sqlite_server.base_url + "/openapi.json").json()
    paths = spec["paths"]
    for path in ("/api/v1/sessions", "/api/v1/sessions/{session_id}", "/api/v1/sessions/{session_id}/recording.csv",
                 "/api/v1/auth/login", "/api/v1/auth/token", "/api/v1/rigs"):
        assert path in paths
    assert {"get", "patch", "delete"} <= set(paths["/api/v1/sessions/{session_id}"])


def test_a_body_that_is_not_json_is_415(student):
    for headers, content in (({"Content-Type": "text/plain"}, b'{"rig": "fractional"}'),
                             ({"Content-Type": "application/x-www-form-urlencoded"}, b"rig=fractional"),
                             ({}, b'{"rig": "fractional"}')):
        err = _envelope(student.post("/sessions", content=content, headers=headers), 415)
        assert err["code"] == "unsupported_media_type" and err["field"] == "body"


def test_malformed_json_says_where(student):
    err = _envelope(student.post("/sessions", content=b'{"rig": "fractional",\n  "name": oops}',
                                 headers={"Content-Type": "application/json"}), 422)
    assert err["field"] == "body"
    assert err["message"] == "body: not valid JSON at line 2 column 11"


def test_other_host_names_are_refused(sqlite_server, student):
    """DNS rebinding: a page of evil.example resolving to 127.0.0.1 sends Host: evil.example."""
    port = sqlite_server.base_url.rsplit(":", 1)[1]
    err = _envelope(student.get("/auth/me", headers={"Host": f"evil.example:{port}"}), 400)
    assert err["code"] == "bad_host" and "evil.example" in err["message"]
    for host in (f"localhost:{port}", f"127.0.0.1:{port}", f"[::1]:{port}"):
        assert student.get("/auth/me", headers={"Host": host}).status_code == 200
    with sqlite_server.client() as anon:
        assert anon.get(sqlite_server.base_url + "/docs").status_code == 200  # public, as before
        assert anon.get(sqlite_server.base_url + "/docs", headers={"Host": "evil.example"}).status_code == 400


def test_a_websocket_with_another_host_name_is_refused(sqlite_server, student):
    import asyncio

    from websockets.asyncio.client import connect
    from websockets.exceptions import InvalidStatus

    sid = student.post("/sessions", json={"rig": "fractional"}).json()["id"]
    token = student.headers["Authorization"].split(" ", 1)[1]
    url = sqlite_server.stream_url(sid, token)

    async def attempt() -> int:
        try:
            async with connect(url, additional_headers={"Host": "evil.example"}):
                return 101
        except InvalidStatus as exc:
            return exc.response.status_code

    assert asyncio.run(attempt()) == 403
