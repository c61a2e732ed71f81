"""The rig scene: nodes exist, and a sample poses them as the physics says."""

import contextlib
import math

import numpy as np
import pytest

from app.viewer import scene as S
from app.viewer.host import start_server


@pytest.fixture(scope="module")
def server():
    server, _ = start_server("scene test")
    yield server
    server.stop()


@pytest.fixture
def rig(server):
    return S.RigScene(server.scene, S.SceneOptions(pendulum=True, pendulum_offset_rad=0.3))


def test_about_x_is_a_unit_rotation_about_x():
    q = np.array(S.about_x(1.2))
    assert np.linalg.norm(q) == pytest.approx(1.0)
    assert q[2] == q[3] == 0.0
    assert 2 * math.atan2(q[1], q[0]) == pytest.approx(1.2)


def test_shaft_turns_by_the_measured_angle_not_the_true_one(rig):
    rig.update({"position": 1.9985, "theta": 2.0, "loadcell_force": 0.0, "coil_current": 0.0})
    np.testing.assert_allclose(rig.shaft.wxyz, S.about_x(1.9985))


def test_true_angle_stands_in_when_no_encoder_angle_is_given(rig):
    rig.update({"theta": -0.7})
    np.testing.assert_allclose(rig.shaft.wxyz, S.about_x(-0.7))


def test_arm_deflects_with_force_by_the_stated_exaggeration(rig):
    force = 20.0
    rig.update({"theta": 0.0, "loadcell_force": force, "coil_current": 0.0})
    drawn = 2 * math.atan2(rig.brake.wxyz[1], rig.brake.wxyz[0])
    true_phi = force / S._LOADCELL.force_per_rad  # F = k r φ
    assert drawn == pytest.approx(S.ARM_EXAGGERATION * true_phi)
    assert f"×{S.ARM_EXAGGERATION:g}" in rig.arm_label.text
    assert "+20.0 N" in rig.arm_label.text


def test_full_scale_deflection_is_visible_but_not_absurd():
    degrees = math.degrees(S.housing_angle_rad(S.FULL_SCALE_N))
    assert 5.0 < degrees < 30.0


def test_colour_follows_coil_current_either_polarity(rig):
    assert S.coil_colour(0.0) == tuple(int(c) for c in S._COLD)
    assert S.coil_colour(S.RATED_COIL_A) == tuple(int(c) for c in S._HOT)
    assert S.coil_colour(-0.1) == S.coil_colour(0.1)
    assert S.coil_colour(10.0) == S.coil_colour(S.RATED_COIL_A)
    rig.update({"theta": 0.0, "coil_current": S.RATED_COIL_A})
    assert tuple(rig.housing.color) == S.coil_colour(S.RATED_COIL_A)


def test_bad_values_do_not_break_the_pose(rig):
    rig.update({"theta": float("nan"), "loadcell_force": float("inf"), "coil_current": None})
    np.testing.assert_allclose(rig.shaft.wxyz, (1.0, 0.0, 0.0, 0.0))
    rig.update(None)


def test_load_visuals_appear_only_where_a_load_applies(server):
    plain = S.RigScene(server.scene, S.SceneOptions())
    assert not plain.pendulum.visible and not plain.flywheel.visible and not plain.coupling.visible
    loaded = S.RigScene(server.scene, S.SceneOptions(pendulum=True, load_inertia_kg_m2=0.08,
                                                     backlash_rad=0.02))
    assert loaded.pendulum.visible and loaded.flywheel.visible and loaded.coupling.visible


def test_configure_shows_a_pendulum_added_while_watching(server):
    rig = S.RigScene(server.scene, S.SceneOptions())
    rig.configure(S.SceneOptions(pendulum=True, pendulum_offset_rad=0.5, backlash_rad=0.03))
    assert rig.pendulum.visible and rig.coupling.visible and rig.jaw.visible
    np.testing.assert_allclose(rig.pendulum.wxyz, S.about_x(0.5))
    rig.configure(S.SceneOptions())
    assert not rig.pendulum.visible and not rig.coupling.visible


def test_a_hung_weight_is_drawn_at_the_arms_end_sized_by_its_mass(server):
    rig = S.RigScene(server.scene, S.SceneOptions(calibration_arm_m=0.1))
    assert rig.weights is not None and not rig.weights.visible
    rig.configure(S.SceneOptions(calibration_arm_m=0.2, calibration_mass_kg=1.0))
    mass = rig.weight
    assert rig.weights.visible and mass.position[1] == pytest.approx(-0.2)
    # Steel, as tall as wide: 1 kg is a 27 mm radius, 8 kg twice that.
    assert mass.radius == pytest.approx(S.weight_radius_m(1.0)) == pytest.approx(0.0273, abs=1e-4)
    assert S.weight_radius_m(8.0) == pytest.approx(2 * S.weight_radius_m(1.0))
    rig.configure(S.SceneOptions(calibration_arm_m=0.2))
    assert not rig.weights.visible and rig.weight is None


def test_dynamic_rig_shows_a_load_machine_coloured_by_its_current(server):
    rig = S.RigScene(server.scene, S.SceneOptions(rig="dynamic", backlash_rad=0.02, load_inertia_kg_m2=0.3))
    assert rig.brake is None and rig.arm_label is None
    rig.update({"t": 1.0, "position": 1.0, "velocity": 2.0, "load_current": S.LOAD_MACHINE_MAX_A, "gap": 0.02})
    np.testing.assert_allclose(rig.shaft.wxyz, S.about_x(1.0))
    np.testing.assert_allclose(rig.coupling.wxyz, S.about_x(0.98))  # load side lags by the gap
    assert tuple(rig.housing.color) == S.heat_colour(1.0, 1.0)


def test_an_unchanged_pose_sends_nothing(rig):
    sample = {"theta": 1.0, "loadcell_force": 5.0, "coil_current": 0.1}
    assert rig.update(sample, 0.0) > 0
    batches = []
    assert rig.update(sample, 1.0, batch=lambda: batches.append(1) or contextlib.nullcontext()) == 0
    assert batches == []  # not even an empty atomic block (it would wake the server's thread)


def test_noise_below_the_visible_threshold_sends_nothing(rig):
    rig.update({"theta": 2.0, "loadcell_force": 5.0, "coil_current": 0.0}, 0.0)
    housing = rig.brake.wxyz.copy()
    # Load-cell noise (σ 0.02 N) turns the drawn housing by ~0.1 mrad: not redrawn.
    assert rig.update({"theta": 2.0 + 0.2 * S.VISIBLE_RAD, "loadcell_force": 5.03, "coil_current": 0.0}, 0.0) == 0
    np.testing.assert_allclose(rig.brake.wxyz, housing)
    # A visible change is sent, and the dead band does not accumulate an offset.
    force = 5.0 + 2 * S.VISIBLE_RAD / S.housing_angle_rad(1.0)
    assert rig.update({"theta": 2.0, "loadcell_force": force, "coil_current": 0.0}, 0.0) == 1
    np.testing.assert_allclose(rig.brake.wxyz, S.about_x(S.housing_angle_rad(force)))


def test_colour_table_matches_the_formula():
    for current in (0.0, 0.01, 0.1, -0.2, S.RATED_COIL_A, 5.0, float("nan")):
        level = min(abs(current) / S.RATED_COIL_A, 1.0) if math.isfinite(current) else 0.0
        rgb = S._COLD + (S._HOT - S._COLD) * (round(level * 24) / 24)
        assert S.coil_colour(current) == tuple(int(c) for c in rgb)
