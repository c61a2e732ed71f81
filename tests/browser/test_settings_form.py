"""Both rigs' forms, as a student meets them: every declared setting is a control,
labelled with its unit, shown only while it applies.

The declarations come from GET /api/v1/rigs (sim's, derived); the page's
overlay only groups them. A rig's page shows its own captions.
"""

from __future__ import annotations

import re

import pytest

from sim.rigs import RIGS

pytestmark = pytest.mark.browser

TIMEOUT_MS = 20_000
#: The page shows these in another unit than SI (said next to the field).
DISPLAY_UNITS = {"rig.sample_period_s": "ms"}
#: Each rig's charts as the student reads their heads: the units are the columns' (GET /rigs), the load
#: cell's the rig display's.
CHARTS = {"fractional": ["Angle [rad]", "Speed [rad/s]", "Control voltage [V]", "Brake torque [N·m]",
                         "Load cell (as torque) [oz-in]"],
          "dynamic": ["Angle [rad]", "Speed [rad/s]", "Armature voltages [V]", "Machine torques [N·m]",
                      "Torque transducer [N·m]", "Backlash: drive − load angle [rad]"]}


def chart_titles(page) -> list[str]:
    return page.eval_on_selector_all(".plot-head .title", "els => els.map((e) => e.textContent)")


def open_rig(page, rig: str) -> None:
    """A new session of ``rig``, selected and loaded (not merely an older one of the same rig)."""
    known = page.evaluate("() => window.__bench.sessions.map((s) => s.id)")
    page.select_option("#rig-kind", rig)
    page.click("#new-session")
    page.wait_for_function("""(known) => { const s = window.__bench.session;
        return s && !known.includes(s.id) && window.__bench.form.rig === s.rig; }""", arg=known, timeout=TIMEOUT_MS)
    assert page.evaluate("() => window.__bench.session.rig") == rig


def controls(page) -> dict[str, dict]:
    """Every control of the form by its setting's path: shown, its label and unit as the page prints them."""
    return page.evaluate("""() => Object.fromEntries([...window.__bench.form.rows.values()].map(({ field, row }) => [
        field.key, { shown: !row.hidden, label: row.querySelector('.name, span')?.textContent ?? '',
                     unit: row.querySelector('.unit')?.textContent ?? null, type: field.type }]))""")


def expected_unit(setting, values) -> str:
    loop = RIGS["fractional"].settings.loop_unit_of(values) if "{loop}" in setting.unit else ""
    return DISPLAY_UNITS.get(setting.path, setting.unit.replace("{loop}", loop))


@pytest.mark.parametrize("rig", ["fractional", "dynamic"])
def test_every_setting_is_a_control_with_its_unit_shown_only_when_it_applies(browser, bench_server, shots, rig):
    context = browser.new_context(viewport={"width": 1280, "height": 900})
    page = context.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    try:
        bench_server.log_in(page)
        open_rig(page, rig)
        kind = RIGS[rig]
        assert chart_titles(page) == CHARTS[rig]
        values = kind.settings.defaults()
        found = controls(page)
        assert set(found) == set(kind.settings.paths)
        for s in kind.settings:
            c = found[s.path]
            assert c["shown"] == s.applies(values), f"{s.path}: shown {c['shown']}, applies {s.applies(values)}"
            assert s.label in c["label"], (s.path, c["label"])
            if s.kind in ("float", "int", "points"):
                assert c["unit"] == expected_unit(s, values), (s.path, c["unit"])
        if rig == "fractional":  # where the brake is chosen, the page says how the physical brake differs
            note = page.inner_text("#f-rig-brake-mode >> xpath=.. >> .note")
            assert "only resists motion" in note and "hysteresis" in note and "clears it" in note
        # A condition flips: the fields that now apply appear, the others go.
        changes = {"fractional": ("#f-controller-kind", "afc", "controller.kind"),
                   "dynamic": ("#f-load-kind", "backlash", "load.kind")}[rig]
        page.select_option(changes[0], changes[1])
        values = kind.validate({changes[2]: changes[1]})
        found = controls(page)
        for s in kind.settings:
            assert found[s.path]["shown"] == s.applies(values), s.path
        for s in kind.settings:
            if s.when and s.applies(values):
                page.locator(f"#f-{s.path.replace('.', '-')}").scroll_into_view_if_needed()
                break
        shots(page, f"settings-{rig}")
        assert not errors, errors
    finally:
        context.close()


def test_the_dynamic_rig_sets_its_load_with_units_and_shows_its_own_captions(browser, bench_server, shots):
    context = browser.new_context(viewport={"width": 1280, "height": 900})
    page = context.new_page()
    try:
        bench_server.log_in(page)
        open_rig(page, "dynamic")
        assert "oz-in" not in page.inner_text("#unit-note") and "N·m" in page.inner_text("#unit-note")
        assert "load machine" in page.inner_text("#view-hint")
        page.select_option("#f-load-kind", "backlash")
        for path, value, unit in (("load.backlash.inertia_kg_m2", "0.25", "kg·m²"),
                                  ("load.backlash.friction_nm_s_per_rad", "0.004", "N·m·s/rad"),
                                  ("load.backlash.stiffness_nm_per_rad", "80", "N·m/rad"),
                                  ("load.backlash.backlash_rad", "0.04", "rad")):
            field = f"#f-{path.replace('.', '-')}"
            assert controls(page)[path]["unit"] == unit
            page.fill(field, value)
            page.press(field, "Enter")
        page.wait_for_function("""() => { const l = window.__bench.session.setup.load;
            return l.kind === 'backlash' && l.backlash.backlash_rad === 0.04 && l.backlash.stiffness_nm_per_rad === 80
                && l.backlash.inertia_kg_m2 === 0.25 && l.backlash.friction_nm_s_per_rad === 0.004; }""",
                               timeout=TIMEOUT_MS)
        page.click("#run")
        page.wait_for_function("() => window.__bench.samples > 2000", timeout=TIMEOUT_MS)
        assert "transducer" in page.inner_text("#readout") and "oz-in" not in page.inner_text("#readout")
        # The readout's units are the columns' as GET /rigs serves them.
        assert re.fullmatch(r"t = \S+ s · ω = \S+ rad/s · drive \S+ N·m · transducer \S+ N·m",
                            page.inner_text("#readout")), page.inner_text("#readout")
        # The backlash chart shows where the drive is in the gap: its angle ahead of the load's, not zero.
        gap = page.evaluate("() => window.__bench.plots.latest.gap")
        assert gap is not None and gap != 0.0
        page.click("#stop")
        shots(page, "dynamic-backlash")
    finally:
        context.close()


def test_a_slider_sends_its_setting_by_its_path(browser, bench_server):
    """A kp from the slider to the API: one PATCH whose setup names the setting by its declared path."""
    context = browser.new_context(viewport={"width": 1280, "height": 900})
    page = context.new_page()
    try:
        bench_server.log_in(page)
        slider = "label[for=f-controller-pid-kp] input[type=range]"
        with page.expect_request(lambda r: r.method == "PATCH" and "/api/v1/sessions/" in r.url) as sent:
            kp = page.eval_on_selector(slider, """(s) => { s.value = String((Number(s.min) + Number(s.max)) / 2);
                s.dispatchEvent(new Event('input')); return Number(s.value); }""")
        assert sent.value.post_data_json == {"setup": {"controller.pid.kp": kp}}
        page.wait_for_function("(kp) => window.__bench.session.setup.controller.pid.kp === kp", arg=kp,
                               timeout=TIMEOUT_MS)
        assert float(page.input_value("#f-controller-pid-kp")) == kp
    finally:
        context.close()
