"""A session's setup decides which load visuals its 3D view shows."""

from types import SimpleNamespace

from app.live.fractional import FractionalSetup, PendulumSetup
from app.viewer.options import is_gone, scene_options


def session(setup, **kw):
    return SimpleNamespace(rig="fractional", setup=setup, deleted=False, status="stopped", **kw)


def test_default_fractional_setup_shows_no_load_visuals():
    options = scene_options(session(FractionalSetup()))
    assert options.rig == "fractional"
    assert not options.pendulum and options.load_inertia_kg_m2 == 0 and options.backlash_rad == 0


def test_an_emulated_pendulum_is_drawn_at_its_offset():
    setup = FractionalSetup()
    setup.load.pendulum = PendulumSetup(gain_v=2.0, offset_rad=1.5708)
    options = scene_options(session(setup))
    assert options.pendulum and options.pendulum_offset_rad == 1.5708


def test_a_deleted_session_is_gone():
    s = session(FractionalSetup())
    assert not is_gone(s)
    s.deleted = True
    assert is_gone(s)


def test_dynamic_rig_draws_inertia_and_only_a_backlash_shafts_gap():
    inertia = session({"load": {"kind": "inertia", "inertia_kg_m2": 0.08, "backlash_rad": 0.02}})
    inertia.rig = "dynamic"
    options = scene_options(inertia)
    assert options.load_inertia_kg_m2 == 0.08 and options.backlash_rad == 0
    shaft = session({"load": {"kind": "backlash_shaft", "backlash_rad": 0.02}})
    shaft.rig = "dynamic"
    assert scene_options(shaft).backlash_rad == 0.02
