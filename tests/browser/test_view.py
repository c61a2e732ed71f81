"""The 3D view in a tab of its own, as a student opens it from the bench:
its title is the session's name, and from the default camera the shaft's
marks and the encoder disc are in sight and turning."""

from __future__ import annotations

import pytest

pytestmark = pytest.mark.browser

TIMEOUT_MS = 20_000
NODE = """(name) => { const m = window.__viserMutable; const n = m && m.nodeRefFromName[name];
  return n ? n.quaternion.toArray() : null; }"""


def api_login(context, bench) -> dict[str, str]:
    r = context.request.post(bench.base_url + "/api/v1/auth/login",
                             data={"username": bench.username, "password": bench.password})
    assert r.ok, r.text()
    return {"X-CSRF-Token": r.json()["csrf_token"]}


def test_view_tab_has_the_session_name_and_shows_the_rig_turning(browser, bench_server, shots):
    context = browser.new_context(viewport={"width": 1000, "height": 700})
    page = context.new_page()
    csrf = api_login(context, bench_server)
    r = context.request.post(bench_server.base_url + "/api/v1/sessions", headers=csrf,
                             data={"rig": "fractional", "name": "Lab 2: step response", "run": True})
    assert r.status == 201, r.text()
    sid = r.json()["id"]
    try:
        page.goto(f"{bench_server.base_url}/sessions/{sid}/view/")
        assert page.title() == "Lab 2: step response — DynoLab 3D view"
        page.wait_for_function(NODE, arg="/rig/shaft/encoder_disc", timeout=TIMEOUT_MS)
        page.wait_for_function(NODE, arg="/rig/shaft/key", timeout=TIMEOUT_MS)
        first = page.evaluate(NODE, "/rig/shaft")
        page.wait_for_function(f"(first) => {{ const q = ({NODE})('/rig/shaft'); "
                               "return q && q.some((v, i) => Math.abs(v - first[i]) > 1e-3); }",
                               arg=first, timeout=TIMEOUT_MS)
        # The encoder disc is in front of the camera, not behind the motor: its centre projects
        # into the picture, and nearer the camera than the motor body's centre.
        where = page.evaluate("""() => {
          const m = window.__viserMutable, cam = m.camera;
          const disc = m.nodeRefFromName['/rig/shaft/encoder_disc'], motor = m.nodeRefFromName['/rig/motor/body'];
          if (!cam || !disc || !motor) return null;
          const p = (n) => { const v = n.getWorldPosition(n.position.clone()); const d = v.distanceTo(cam.position);
                             v.project(cam); return [v.x, v.y, d]; };
          return { disc: p(disc), motor: p(motor) };
        }""")
        assert where is not None
        assert abs(where["disc"][0]) < 1 and abs(where["disc"][1]) < 1, where
        assert where["disc"][2] < where["motor"][2], where
        page.wait_for_timeout(1500)
        shots(page, "view-default-camera")
    finally:
        context.request.delete(f"{bench_server.base_url}/api/v1/sessions/{sid}", headers=csrf)
        context.close()
