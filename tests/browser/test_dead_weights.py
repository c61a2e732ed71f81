"""Dead weights on the bench: hang a mass from the form, the load-cell plot rises by m·g·L and the
3D view draws the weight at the arm's end.

Screenshots go to the test's tmp_path and to out/browser/ (gitignored).
"""

from __future__ import annotations

import pytest

from sim.loadcell import STANDARD_GRAVITY_M_S2
from sim.rigs import FRACTIONAL
from tests.browser.conftest import OUT_DIR

pytestmark = pytest.mark.browser

TIMEOUT_MS = 20_000
MASS_KG = 1.0

NODE = """(name) => { const m = window.__viserMutable; const n = m && m.nodeRefFromName[name];
  if (!n) return null; let shown = true; for (let o = n; o; o = o.parent) shown = shown && o.visible;
  return shown; }"""


def test_hanging_a_weight_moves_the_load_cell_plot_and_draws_it(browser, bench_server, shots):
    context = browser.new_context(viewport={"width": 1280, "height": 900}, view=True)
    page = context.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    try:
        bench_server.log_in(page)
        # A session of its own: the demo student's earlier sessions (other tests on this server) may carry a
        # brake load that the cell would read.
        before = page.evaluate("() => window.__bench.session?.id")
        page.click("#new-session")
        page.wait_for_function("(b) => window.__bench.session && window.__bench.session.id !== b", arg=before,
                               timeout=TIMEOUT_MS)
        page.click("#run")
        page.wait_for_function("() => window.__bench.session.status === 'running'", timeout=TIMEOUT_MS)
        page.wait_for_function("() => window.__bench.plots.points > 50", timeout=TIMEOUT_MS)
        bare = page.evaluate("() => window.__bench.plots.latest.loadcell_force")
        assert abs(bare) < 0.2, bare  # no brake load, no weight: the cell reads its noise

        page.click("summary:has-text('Calibration weights')")
        row = page.locator("label.field", has=page.locator("#f-rig-calibration-mass_kg"))
        text = row.inner_text()
        assert "Hung mass" in text and "kg" in text and "m·g·L" in text, text

        view = page.query_selector("#view").content_frame()
        page.frame_locator("#view").locator("canvas").first.wait_for(timeout=TIMEOUT_MS)
        view.wait_for_function("() => window.__viserMutable && window.__viserMutable.nodeRefFromName['/rig/shaft']",
                               timeout=TIMEOUT_MS)
        assert not view.evaluate(NODE, "/rig/brake/weights"), "no weight is drawn before one hangs"

        page.fill("#f-rig-calibration-mass_kg", str(MASS_KG))
        page.press("#f-rig-calibration-mass_kg", "Enter")
        page.wait_for_function("() => document.getElementById('apply-state').textContent.includes('Applied')",
                               timeout=TIMEOUT_MS)
        # The cell's arm is the declared default: the reading rises by m g L / r newtons.
        cell_arm = FRACTIONAL.settings["rig.loadcell.arm_m"].default
        calibration_arm = FRACTIONAL.settings["rig.calibration.arm_m"].default
        assert isinstance(cell_arm, float) and isinstance(calibration_arm, float)
        expected = MASS_KG * STANDARD_GRAVITY_M_S2 * calibration_arm / cell_arm
        page.wait_for_function(f"() => Math.abs(window.__bench.plots.latest.loadcell_force - {expected}) < 0.1",
                               timeout=TIMEOUT_MS)
        view.wait_for_function(f"() => ({NODE})('/rig/brake/weights/mass') === true", timeout=TIMEOUT_MS)
        page.wait_for_timeout(1500)  # let SwiftShader paint a few frames
        shots(page, "bench-dead-weight")
        group = page.locator("details", has=page.locator("#f-rig-calibration-mass_kg"))
        group.scroll_into_view_if_needed()
        group.screenshot(path=str(OUT_DIR / "bench-dead-weight-form.png"))
        # The view alone, at its size on the page: is the weight where the arm ends, and readable?
        page.locator("#view").screenshot(path=str(OUT_DIR / "bench-dead-weight-view.png"))

        page.click("#stop")
        page.wait_for_function("() => window.__bench.session.status === 'stopped'", timeout=TIMEOUT_MS)
        assert not errors, errors
    finally:
        context.close()
