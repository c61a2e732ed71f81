"""A setting added to sim's declarations — here a made-up one, in a fixture —
arrives everywhere with nothing else written: the API's schema and its
validation, the page's form (with its unit, slider and rule), the CSV
preamble and `dynolab experiment --params`.
"""

from __future__ import annotations

import csv as csv_module
import dataclasses
import json
import subprocess
import sys

import httpx
import pytest

import sim.rigs
from sim.settings import Setting

pytestmark = pytest.mark.browser

TIMEOUT_MS = 20_000
BRUSH = Setting("rig.motor.brush_drop_v", "float", 0.3, "Brush drop", "Voltage lost across the brushes.", "V",
                0.0, 2.0, slider=(0.0, 1.0))
#: Registers the setting, then runs the CLI as a student would.
CLI = ("import sys, dataclasses, sim.rigs.fractional.settings as FS; from sim.settings import Setting; "
       "FS.SETTINGS = FS.SETTINGS.plus(Setting('rig.motor.brush_drop_v', 'float', 0.3, 'Brush drop', "
       "'Voltage lost across the brushes.', 'V', 0.0, 2.0, slider=(0.0, 1.0))); "
       "from app.cli import main; sys.exit(main(sys.argv[1:]))")


@pytest.fixture(scope="module")
def inventive_server(serve, tmp_path_factory):
    frac = sim.rigs.RIGS["fractional"]
    sim.rigs.RIGS["fractional"] = dataclasses.replace(frac, settings=frac.settings.plus(BRUSH))
    try:
        with serve(tmp_path_factory.mktemp("inventive")) as bench:
            yield bench
    finally:
        sim.rigs.RIGS["fractional"] = frac


def test_a_made_up_setting_arrives_in_the_api_the_page_the_csv_and_the_cli(browser, inventive_server):
    bench = inventive_server
    with httpx.Client(base_url=bench.base_url + "/api/v1", timeout=30) as c:
        token = c.post("/auth/token", data={"username": bench.username, "password": bench.password}).json()
        c.headers["Authorization"] = f"Bearer {token['access_token']}"
        schema = c.get(bench.base_url + "/openapi.json").json()["components"]["schemas"]["FractionalSetup"]
        leaf = schema["properties"]["rig"]["properties"]["motor"]["properties"]["brush_drop_v"]
        assert (leaf["default"], leaf["minimum"], leaf["maximum"], leaf["x-unit"]) == (0.3, 0.0, 2.0, "V")
        bad = c.post("/sessions", json={"rig": "fractional", "setup": {"rig": {"motor": {"brush_drop_v": 5}}}})
        assert bad.status_code == 422 and bad.json()["error"]["field"] == "rig.motor.brush_drop_v"
        made = c.post("/sessions", json={"rig": "fractional", "setup": {"rig": {"motor": {"brush_drop_v": 0.7}}}})
        assert made.status_code == 201 and made.json()["setup"]["rig"]["motor"]["brush_drop_v"] == 0.7
        csv = c.get(f"/sessions/{made.json()['id']}/recording.csv").text
        # A preamble line is a CSV row: its label, then the settings' JSON as one cell.
        line = next(row for row in csv_module.reader(csv.splitlines()) if row and row[0] == "# rig settings")
        assert json.loads(line[1])["rig.motor.brush_drop_v"] == {"value": 0.7, "unit": "V"}

    context = browser.new_context(viewport={"width": 1280, "height": 900})
    page = context.new_page()
    try:
        page.goto(bench.base_url + "/")
        page.fill("input[name=username]", bench.username)
        page.fill("input[name=password]", bench.password)
        page.click("#login-form button[type=submit]")
        page.wait_for_function("() => window.__bench.form && window.__bench.form.rig === 'fractional'",
                               timeout=TIMEOUT_MS)
        row = page.evaluate("""() => { const r = window.__bench.form.rows.get('rig.motor.brush_drop_v');
            const q = (s) => r.row.querySelector(s);
            return r && { label: q('.name').textContent, unit: q('.unit').textContent,
                          lo: q('input[type=range]').min, hi: q('input[type=range]').max }; }""")
        assert row == {"label": "Brush drop", "unit": "V", "lo": "0", "hi": "1"}
        page.locator("summary", has_text="Motor").click()
        page.fill("#f-rig-motor-brush_drop_v", "3")
        page.press("#f-rig-motor-brush_drop_v", "Enter")
        page.wait_for_selector(".message:has-text('rig.motor.brush_drop_v: must be in [0, 2] V')", timeout=TIMEOUT_MS)
    finally:
        context.close()

    out = subprocess.run([sys.executable, "-c", CLI, "experiment", "afc", "--params"], capture_output=True,
                         text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["rig.motor.brush_drop_v"]["default"] == 0.3
