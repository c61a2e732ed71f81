"""A session's resolved setup decides which load visuals its 3D view shows."""

from types import SimpleNamespace

from app.viewer.options import is_gone, scene_options
from sim.rigs import RIGS


def session(kind: str, **changes):
    setup = RIGS[kind].validate(changes)
    return SimpleNamespace(rig=kind, setup=setup, deleted=False, status="stopped")


def test_default_fractional_setup_shows_no_load_visuals():
    options = scene_options(session("fractional"))
    assert options.rig == "fractional"
    assert not options.pendulum and options.load_inertia_kg_m2 == 0 and options.backlash_rad == 0


def test_an_emulated_pendulum_is_drawn_at_its_offset():
    options = scene_options(session("fractional", load={"pendulum": {"gain_v": 2.0, "offset_rad": 1.5708}}))
    assert options.pendulum and options.pendulum_offset_rad == 1.5708


def test_hung_weights_are_drawn_from_their_declared_settings():
    bare = scene_options(session("fractional"))
    assert bare.calibration_mass_kg == 0.0
    assert bare.calibration_arm_m == RIGS["fractional"].settings["rig.calibration.arm_m"].default
    hung = scene_options(session("fractional", rig={"calibration": {"arm_m": 0.25, "mass_kg": 1.5}}))
    assert (hung.calibration_arm_m, hung.calibration_mass_kg) == (0.25, 1.5)


def test_a_deleted_session_is_gone():
    s = session("fractional")
    assert not is_gone(s)
    s.deleted = True
    assert is_gone(s)


DYNAMIC = RIGS["dynamic"].settings


def test_the_default_dynamic_rig_draws_its_flywheel_from_sims_default():
    # The API's default load is sim's InertiaLoad at its declared inertia, and no gap to draw.
    options = scene_options(session("dynamic"))
    assert options.load_inertia_kg_m2 == DYNAMIC["load.inertia.inertia_kg_m2"].default > 0
    assert options.backlash_rad == 0


def test_a_backlash_shaft_draws_its_gap_and_its_own_inertia():
    options = scene_options(session("dynamic", load={"kind": "backlash"}))
    assert options.backlash_rad == DYNAMIC["load.backlash.backlash_rad"].default > 0
    assert options.load_inertia_kg_m2 == DYNAMIC["load.backlash.inertia_kg_m2"].default
    options = scene_options(session("dynamic", load={"kind": "backlash", "backlash": {"backlash_rad": 0.05}}))
    assert options.backlash_rad == 0.05


def test_an_idle_load_machine_draws_nothing():
    options = scene_options(session("dynamic", load={"kind": "none"}))
    assert options.load_inertia_kg_m2 == 0 and options.backlash_rad == 0


def test_a_labs_hidden_inertia_is_drawn_at_the_default_not_the_students_own():
    """The flywheel's radius grows with its inertia: drawn from a lab's hidden variant, it would give it away."""
    s = session("dynamic", load={"inertia": {"inertia_kg_m2": 0.0731}})
    assert scene_options(s).load_inertia_kg_m2 == 0.0731  # an open bench: what the student set
    s.hidden = frozenset({"load.inertia.inertia_kg_m2"})
    assert scene_options(s).load_inertia_kg_m2 == DYNAMIC["load.inertia.inertia_kg_m2"].default != 0.0731


def test_every_setting_the_picture_reads_is_declared_by_its_rig():
    """Read by declared path: each is the rig's, and each dynamic load kind but none has the inertia it draws."""
    from app.viewer.options import READS

    for rig, paths in READS.items():
        assert set(paths) <= set(RIGS[rig].settings.paths), rig
    kinds = [k for k, _ in RIGS["dynamic"].settings["load.kind"].choices if k != "none"]
    assert {f"load.{k}.inertia_kg_m2" for k in kinds} <= set(READS["dynamic"])
