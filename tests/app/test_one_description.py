"""One description of every rig setting: each declared setting appears, with the
same default, unit and range, in the API's JSON Schema (OpenAPI and GET /rigs)
and in `dynolab experiment --params`, and the API refuses by the same rule.
"""

from __future__ import annotations

import json
import subprocess
import sys
from functools import cache

import pytest

from sim.rigs import RIGS
from sim.settings import Setting

#: An experiment of each rig whose rig keys keep sim's defaults (AFC sets only the paper's emulated brake).
EXPERIMENT_OF = {"fractional": "afc", "dynamic": "lv-inertia"}
EXPERIMENT_DEFAULTS = {"afc": {"rig.brake.mode": "emulated"}, "lv-inertia": {}}


@cache
def params(experiment: str) -> dict:
    out = subprocess.run([sys.executable, "-m", "app.cli", "experiment", experiment, "--params"],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)


def leaf(schema: dict, path: str) -> dict:
    node = schema
    for part in path.split("."):
        assert node.get("additionalProperties") is False, f"{path}: an unknown key would be accepted"
        node = node["properties"][part]
    return node


def check_schema_leaf(node: dict, s: Setting, unit: str, min_sample_period_s: float = 0.0) -> None:
    """``min_sample_period_s``: a live server's floor on the period, published where above sim's minimum."""
    assert node["title"] == s.label and s.description in node["description"]
    if s.path == "rig.sample_period_s" and min_sample_period_s > (s.minimum or 0):
        assert node["minimum"] == min_sample_period_s and node["maximum"] == s.maximum
        return
    default = [list(p) for p in s.default] if isinstance(s.default, tuple) else s.default
    assert node["default"] == default
    if unit:
        assert node["x-unit"] == unit
    if s.kind in ("float", "int"):
        lo = "exclusiveMinimum" if s.exclusive_minimum else "minimum"
        hi = "exclusiveMaximum" if s.exclusive_maximum else "maximum"
        assert (node[lo], node[hi]) == (s.minimum, s.maximum)
        assert node["type"] == ("number" if s.kind == "float" else "integer")
    if s.kind == "choice":
        assert node["enum"] == list(s.choice_values)
    if s.when:
        assert node["x-when"] == [w.describe() for w in s.when]


@pytest.mark.parametrize("rig", list(RIGS))
def test_every_setting_is_in_the_openapi_and_the_rigs_listing_with_its_default_unit_and_range(sqlite_server, rig):
    kind = RIGS[rig]
    _, c = sqlite_server.user_client()
    with c:
        openapi = c.get(sqlite_server.base_url + "/openapi.json").json()
        listed = {r["rig"]: r for r in c.get("/rigs").json()["data"]}[rig]
    component = openapi["components"]["schemas"][f"{rig.capitalize()}Setup"]
    # The request and response bodies point at it, so /docs shows it.
    # A new session's body is one per rig (oneOf on `rig`), its setup that rig's.
    for body in (f"{rig.capitalize()}SessionCreate", "SessionUpdate", "SessionPublic"):
        setup = openapi["components"]["schemas"][body]["properties"]["setup"]
        assert {"$ref": f"#/components/schemas/{rig.capitalize()}Setup"} in setup["anyOf"], body
    loop = kind.settings.loop_unit_of(kind.settings.defaults())
    described = {d["path"]: d for d in listed["settings"]}
    assert list(described) == list(kind.settings.paths)
    for s in kind.settings:
        unit = s.unit_in(loop)
        floor = sqlite_server.settings.min_sample_period_s
        check_schema_leaf(leaf(component, s.path), s, unit, floor)
        check_schema_leaf(leaf(listed["setup_schema"], s.path), s, unit, floor)
        assert described[s.path] == s.describe(loop)


@pytest.mark.parametrize("rig", list(RIGS))
def test_every_rig_setting_is_an_experiment_key_by_the_same_path(rig):
    experiment = EXPERIMENT_OF[rig]
    keys = params(experiment)
    for s in RIGS[rig].settings.under("rig"):
        p = keys[s.path]
        assert p["unit"] == s.unit and p["kind"] == s.kind, s.path
        assert p["default"] == EXPERIMENT_DEFAULTS[experiment].get(s.path, s.default), s.path
        if s.kind in ("float", "int"):
            assert (p["minimum"], p["maximum"]) == (s.minimum, s.maximum), s.path


def out_of_range(s: Setting) -> float:
    assert s.minimum is not None and s.maximum is not None
    return s.maximum * 2 + 1 if s.maximum > 0 else s.maximum + 1


@pytest.mark.parametrize("rig", list(RIGS))
def test_the_api_and_the_cli_refuse_every_out_of_range_number_naming_its_path(sqlite_server, rig):
    kind = RIGS[rig]
    _, c = sqlite_server.user_client()
    numbers = [s for s in kind.settings if s.kind in ("float", "int")]
    with c:
        for s in numbers:
            setup: dict = {}
            node = setup
            *parents, name = s.path.split(".")
            for part in parents:
                node = node.setdefault(part, {})
            node[name] = out_of_range(s)
            r = c.post("/sessions", json={"rig": rig, "setup": setup})
            assert r.status_code == 422, (s.path, r.text)
            assert r.json()["error"]["field"] == s.path
        assert c.get("/sessions").json()["count"] == 0  # nothing was made on the way
    s = kind.settings.under("rig")[0]
    out = subprocess.run([sys.executable, "-m", "app.cli", "experiment", EXPERIMENT_OF[rig], "--set",
                          f"{s.path}={out_of_range(s)}"], capture_output=True, text=True, timeout=300)
    assert out.returncode == 2 and s.path in out.stderr


def test_strict_numbers_and_unknown_paths_are_refused(sqlite_server):
    _, c = sqlite_server.user_client()
    with c:
        for bad in ({"controller": {"pid": {"kp": "1"}}}, {"controller": {"pid": {"kp": True}}},
                    {"rig": {"encoder": {"lines": 10.5}}}, {"controller": {"pid": {"kq": 1}}}):
            r = c.post("/sessions", json={"rig": "fractional", "setup": bad})
            assert r.status_code == 422
            assert r.json()["error"]["field"].startswith(("controller.pid.k", "rig.encoder.lines"))
