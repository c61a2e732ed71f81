"""The rig drawn in viser: nodes built once, then posed from the newest sample.

World frame: +Z up, the shaft along +X, lengths in metres and roughly to
scale. Everything that turns with the shaft is a child of ``/rig/shaft``, so
one orientation message per frame moves the shaft, both encoder and brake
discs and the pendulum together. The brake housing and its moment arm are
children of ``/rig/brake``, posed from the load-cell force; so is the
calibration arm with its dead weight, shown while a mass hangs on it.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable, Mapping
from contextlib import AbstractContextManager as ContextManager
from dataclasses import dataclass
from typing import Any

import numpy as np

from sim.loadcell import STANDARD_GRAVITY_M_S2, LoadCellParams
from sim.rigs.fractional.brake import BrakeParams

SHAFT_HEIGHT_M = 0.12
# The housing turns a few milliradians at full scale; drawn ×50 it is visible.
ARM_EXAGGERATION = 50.0
_LOADCELL = LoadCellParams()
_BRAKE = BrakeParams()
ARM_M = _LOADCELL.arm_m
FULL_SCALE_N = _LOADCELL.full_scale_n
RATED_COIL_A = _BRAKE.rated_current_a
# The dynamic rig's load machine (paper 000) is limited to 40 A.
LOAD_MACHINE_MAX_A = 40.0
# Colours are quantised so a steady current sends no colour messages.
_COLOUR_LEVELS = 24
_LABEL_PERIOD_S = 0.2
# A turn smaller than this is not drawn again: 1 mrad moves the encoder disc's rim
# (r = 35 mm) by 35 µm and the drawn arm's tip by 0.1 mm, under a pixel in the bench's
# view. It keeps the load cell's noise (σ 0.02 N ≈ 0.13 mrad drawn) and a rig at
# rest from costing a message, a frame and a wake-up of the view server 30 times a
# second: at 50 watched sessions those are most of the server's CPU.
VISIBLE_RAD = 1e-3

_COLD = np.array([150, 155, 165])
_HOT = np.array([235, 70, 20])
_STEEL = (185, 190, 198)
_MOTOR = (60, 85, 125)
_BASE = (70, 72, 78)
_ACCENT = (250, 250, 250)
_MARK = (255, 140, 0)
#: Labels: large enough to read in the bench's 360 px view, each placed apart from the others.
_LABEL_SCALE = 1.1
#: The dead weight is drawn as a steel cylinder as tall as it is wide, so its size says its mass.
STEEL_KG_M3 = 7850.0
#: The calibration arm sits just past the housing's end (±35 mm along the shaft), clear of the cell's arm.
_CAL_X = 0.045


def weight_radius_m(mass_kg: float) -> float:
    """Radius of a steel cylinder of height 2r holding ``mass_kg``: m = 2π r³ ρ (1 kg: 27 mm)."""
    return (max(mass_kg, 0.0) / (2 * math.pi * STEEL_KG_M3)) ** (1 / 3)


def about_x(angle_rad: float) -> tuple[float, float, float, float]:
    """Unit quaternion (w, x, y, z) of a rotation by ``angle_rad`` about +X."""
    half = 0.5 * angle_rad
    return (math.cos(half), math.sin(half), 0.0, 0.0)


# A cylinder's axis is its local Z: this turns it onto +X.
_Z_TO_X = (math.cos(math.pi / 4), 0.0, math.sin(math.pi / 4), 0.0)


def _heat_step(current_a: float, full_a: float) -> int:
    level = min(abs(current_a) / full_a, 1.0) if math.isfinite(current_a) else 0.0
    return round(level * _COLOUR_LEVELS)


# Worked out once: the pump looks a colour up 30 times a second per scene.
_HEAT: tuple[tuple[int, int, int], ...] = tuple(
    (int(r), int(g), int(b)) for r, g, b in (_COLD + (_HOT - _COLD) * (k / _COLOUR_LEVELS)
                                             for k in range(_COLOUR_LEVELS + 1)))


def heat_colour(current_a: float, full_a: float) -> tuple[int, int, int]:
    """Grey at no current, orange-red at ``full_a`` (either polarity), in a few steps."""
    return _HEAT[_heat_step(current_a, full_a)]


def coil_colour(current_a: float) -> tuple[int, int, int]:
    """The brake housing: grey with the coil off, orange-red at rated current."""
    return heat_colour(current_a, RATED_COIL_A)


def housing_angle_rad(force_n: float) -> float:
    """Drawn angle of the brake housing and arm: the true ``φ = F / (k r)``, exaggerated.

    The arm points to −Y (towards the default camera); a positive angle about
    +X, from a positive force, presses its tip down onto the cell.
    """
    if not math.isfinite(force_n):
        return 0.0
    return _DRAWN_RAD_PER_N * force_n


_DRAWN_RAD_PER_N = ARM_EXAGGERATION / _LOADCELL.force_per_rad


@dataclass(frozen=True)
class SceneOptions:
    """What the emulated load adds to the picture; zero means "not shown"."""

    rig: str = "fractional"
    pendulum: bool = False
    pendulum_offset_rad: float = 0.0
    load_inertia_kg_m2: float = 0.0
    backlash_rad: float = 0.0
    calibration_arm_m: float = 0.0
    calibration_mass_kg: float = 0.0


def _finite(sample: Mapping[str, float], key: str, default: float = 0.0) -> float:
    value = sample.get(key, default)
    try:
        value = float(value)
    except (TypeError, ValueError):
        return default
    return value if math.isfinite(value) else default


def _moved(angle: float, shown: float | None) -> bool:
    return shown is None or abs(angle - shown) >= VISIBLE_RAD


class RigScene:
    """Builds the rig under ``/rig`` of a viser scene and poses it from samples.

    ``scene`` is a server's (or a client's) ``SceneApi``. ``update`` sends only
    what visibly changed since it last sent it (angles by ``VISIBLE_RAD``,
    colours by step, the label's text), so an unchanged pose sends nothing.
    """

    def __init__(self, scene, options: SceneOptions = SceneOptions()):
        self.scene = scene
        self.options = options
        self._colour = coil_colour(0.0)
        self._label_text = ""
        self._label_due_s = 0.0
        # The angles last sent (None: not yet), compared as floats: viser's own
        # check of an unchanged value (np.allclose) costs ~20 µs a node.
        self._shown_shaft: float | None = None
        self._shown_housing: float | None = None
        self._shown_coupling: float | None = None
        self._build()

    def _cylinder_x(self, name: str, radius: float, length: float, colour, x: float, **kw):
        return self.scene.add_cylinder(name, radius=radius, height=length, color=colour,
                                       wxyz=_Z_TO_X, position=(x, 0.0, 0.0), **kw)

    def _build(self) -> None:
        s, h = self.scene, SHAFT_HEIGHT_M
        s.set_up_direction("+z")
        s.add_box("/rig/base", color=_BASE, dimensions=(0.62, 0.26, 0.02), position=(0.0, -0.03, 0.01))
        self._build_motor(h)
        self.shaft = s.add_frame("/rig/shaft", show_axes=False, position=(0.0, 0.0, h))
        self._cylinder_x("/rig/shaft/rod", 0.006, 0.52, _STEEL, 0.0)
        # A plain steel rod looks the same at every angle: an orange key along it shows it turning.
        s.add_box("/rig/shaft/key", color=_MARK, dimensions=(0.40, 0.004, 0.004), position=(0.02, 0.0, 0.0062))
        self._build_encoder()
        self.brake = self.arm_label = self.weights = None
        if self.options.rig == "dynamic":
            self._build_load_machine(h)
        else:
            self._build_brake(h)
            self._build_loadcell(h)
        self._build_loads()

    def _build_motor(self, h: float) -> None:
        s = self.scene
        s.add_frame("/rig/motor", show_axes=False, position=(-0.13, 0.0, h))
        self._cylinder_x("/rig/motor/body", 0.045, 0.13, _MOTOR, 0.0)
        self._cylinder_x("/rig/motor/endcap", 0.047, 0.012, (40, 45, 55), -0.068)
        s.add_box("/rig/motor/foot", color=_BASE, dimensions=(0.10, 0.07, h - 0.065),
                  position=(0.0, 0.0, 0.02 + (h - 0.065) / 2 - h))
        name = "drive machine" if self.options.rig == "dynamic" else "DC motor"
        s.add_label("/rig/motor/label", name, position=(0.0, 0.0, 0.055), anchor="bottom-center",
                    font_screen_scale=_LABEL_SCALE)

    def _build_encoder(self) -> None:
        s = self.scene
        # The disc turns with the shaft; its white index mark and spokes show the angle.
        self._cylinder_x("/rig/shaft/encoder_disc", 0.035, 0.003, (205, 170, 60), -0.225, opacity=0.9)
        s.add_box("/rig/shaft/encoder_index", color=_ACCENT, dimensions=(0.0045, 0.006, 0.02),
                  position=(-0.225, 0.0, 0.024))
        for k in range(8):
            a = k * math.pi / 4
            s.add_box(f"/rig/shaft/encoder_spoke{k}", color=(60, 50, 20), dimensions=(0.004, 0.0025, 0.012),
                      wxyz=about_x(a), position=(-0.225, -0.015 * math.sin(a), 0.015 * math.cos(a)))
        s.add_box("/rig/encoder_head", color=(30, 30, 30), dimensions=(0.016, 0.02, 0.018),
                  position=(-0.225, 0.0, SHAFT_HEIGHT_M + 0.043))
        # Below the disc: above it the motor's label sits in the same line of sight.
        s.add_label("/rig/encoder_label", "encoder disc", position=(-0.235, 0.0, SHAFT_HEIGHT_M - 0.045),
                    anchor="top-center", font_screen_scale=_LABEL_SCALE)

    def _build_load_machine(self, h: float) -> None:
        """Paper 000: a second DC machine, LV-controlled, through a torque transducer."""
        s = self.scene
        s.add_box("/rig/transducer", color=(40, 110, 160), dimensions=(0.03, 0.05, 0.05), position=(0.0, 0.0, h))
        s.add_label("/rig/transducer_label", "torque transducer", position=(0.0, 0.0, h - 0.04),
                    anchor="top-center", font_screen_scale=_LABEL_SCALE)
        s.add_frame("/rig/load_machine", show_axes=False, position=(0.14, 0.0, h))
        self.housing = self._cylinder_x("/rig/load_machine/body", 0.045, 0.12, self._colour, 0.0)
        s.add_box("/rig/load_machine/foot", color=_BASE, dimensions=(0.10, 0.07, h - 0.065),
                  position=(0.0, 0.0, 0.02 + (h - 0.065) / 2 - h))
        s.add_label("/rig/load_machine/label", "load machine (LV)", position=(0.0, 0.0, 0.055),
                    anchor="bottom-center", font_screen_scale=_LABEL_SCALE)

    def _build_brake(self, h: float) -> None:
        s = self.scene
        self._cylinder_x("/rig/shaft/brake_rotor", 0.042, 0.01, (120, 120, 130), 0.13)
        # A bar across the rotor, white one end and orange the other: seen through the housing, it spins.
        s.add_box("/rig/shaft/brake_rotor_mark", color=_ACCENT, dimensions=(0.0115, 0.008, 0.04),
                  position=(0.13, 0.0, 0.02))
        s.add_box("/rig/shaft/brake_rotor_mark2", color=_MARK, dimensions=(0.0115, 0.008, 0.04),
                  position=(0.13, 0.0, -0.02))
        s.add_box("/rig/brake_stand", color=_BASE, dimensions=(0.05, 0.08, h - 0.06),
                  position=(0.13, 0.0, 0.02 + (h - 0.06) / 2))
        self.brake = s.add_frame("/rig/brake", show_axes=False, position=(0.13, 0.0, h))
        self.housing = s.add_cylinder("/rig/brake/housing", radius=0.058, height=0.07, color=self._colour,
                                      wxyz=_Z_TO_X, opacity=0.45, side="double")
        # The moment arm runs out along −Y to the cell under its tip at r = arm_m.
        s.add_box("/rig/brake/arm", color=(210, 210, 215), dimensions=(0.014, ARM_M - 0.05, 0.01),
                  position=(0.0, -0.05 - (ARM_M - 0.05) / 2, 0.0))
        s.add_box("/rig/brake/arm_tip", color=(230, 120, 30), dimensions=(0.02, 0.012, 0.006),
                  position=(0.0, -ARM_M, -0.008))
        self._weight_parts: list[Any] = []
        self.weight: Any = None
        self.weights = s.add_frame("/rig/brake/weights", show_axes=False, visible=False)
        self._build_weights(self.options)
        s.add_label("/rig/brake_label", "hysteresis brake", position=(0.13, 0.03, h + 0.065),
                    anchor="bottom-center", font_screen_scale=_LABEL_SCALE)

    def _build_weights(self, o: SceneOptions) -> None:
        """The calibration arm out along −Y (where a weight presses the cell), the mass hung from its end."""
        assert self.weights is not None
        for part in self._weight_parts:
            part.remove()
        self._weight_parts = []
        self.weight = None
        shown = o.calibration_mass_kg > 0 and o.calibration_arm_m > 0
        self.weights.visible = shown
        if not shown:
            return
        s, arm, mass = self.scene, o.calibration_arm_m, o.calibration_mass_kg
        r = weight_radius_m(mass)
        hook = 0.02
        torque = mass * STANDARD_GRAVITY_M_S2 * arm
        self.weight = s.add_cylinder("/rig/brake/weights/mass", radius=r, height=2 * r, color=(190, 150, 60),
                                     position=(_CAL_X, -arm, -hook - r))
        self._weight_parts = [
            self.weight,
            s.add_box("/rig/brake/weights/arm", color=(120, 125, 135), dimensions=(0.01, arm, 0.008),
                      position=(_CAL_X, -arm / 2, 0.0)),
            s.add_box("/rig/brake/weights/hook", color=(40, 40, 40), dimensions=(0.002, 0.002, hook),
                      position=(_CAL_X, -arm, -hook / 2)),
            # On the base in front of the weight: beside it the label ran out of the bench's narrow view,
            # just under it the load cell's label covered it.
            s.add_label("/rig/brake/weights/label", f"{mass:g} kg: m·g·L = {torque:.3g} N·m",
                        position=(_CAL_X - 0.02, -arm - 0.04, 0.02 - SHAFT_HEIGHT_M), anchor="top-center",
                        font_screen_scale=_LABEL_SCALE),
        ]

    def _build_loadcell(self, h: float) -> None:
        s = self.scene
        top = h - 0.011
        s.add_cylinder("/rig/loadcell", radius=0.011, height=0.03, color=(90, 160, 110),
                       position=(0.13, -ARM_M, top - 0.015))
        s.add_box("/rig/loadcell_post", color=_BASE, dimensions=(0.03, 0.03, top - 0.05),
                  position=(0.13, -ARM_M, 0.02 + (top - 0.05) / 2))
        # A gauge beside the tip: where the tip would sit at 0, ±½ and ±1 full scale.
        points, marks = [], []
        for frac in (-1.0, -0.5, 0.0, 0.5, 1.0):
            angle = housing_angle_rad(frac * FULL_SCALE_N)
            y, z = -ARM_M * math.cos(angle), -ARM_M * math.sin(angle)
            half = 0.012 if frac == 0 else 0.006
            points.append(((0.145, y, h + z), (0.145, y - half, h + z)))
            marks.append(frac)
        colours = np.tile(np.array([[40, 40, 40]], dtype=np.uint8), (len(points), 2, 1))
        s.add_line_segments("/rig/gauge", np.asarray(points, dtype=np.float32), colours, thickness=0.0015)
        self.arm_label = s.add_label(
            "/rig/arm_label", self._arm_text(0.0), position=(0.17, -ARM_M - 0.015, h + 0.02), anchor="bottom-left",
            font_screen_scale=_LABEL_SCALE)
        # One label for the cell and its gauge, under both: beside the arm it covered the brake.
        s.add_label("/rig/loadcell_label", f"load cell (ticks: 0, ±½, ±1 × {FULL_SCALE_N:g} N)",
                    position=(0.13, -ARM_M - 0.02, 0.035), anchor="top-center", font_screen_scale=_LABEL_SCALE)

    def _build_loads(self) -> None:
        s, o = self.scene, self.options
        # The pendulum hangs from the shaft's end and turns with it: drawn angle θ + offset.
        self.pendulum = s.add_frame("/rig/shaft/pendulum", show_axes=False, position=(0.27, 0.0, 0.0),
                                    wxyz=about_x(o.pendulum_offset_rad), visible=o.pendulum)
        s.add_box("/rig/shaft/pendulum/rod", color=(150, 110, 70), dimensions=(0.006, 0.006, 0.085),
                  position=(0.0, 0.0, -0.0425))
        s.add_icosphere("/rig/shaft/pendulum/bob", radius=0.016, color=(200, 60, 60), position=(0.0, 0.0, -0.09))
        radius = 0.03 + 0.25 * o.load_inertia_kg_m2 ** 0.25 if o.load_inertia_kg_m2 > 0 else 0.04
        self.flywheel = s.add_cylinder("/rig/shaft/flywheel", radius=min(radius, 0.11), height=0.02,
                                       color=(95, 95, 105), wxyz=_Z_TO_X, position=(0.23, 0.0, 0.0),
                                       visible=o.load_inertia_kg_m2 > 0)
        # Backlash: the jaw on the shaft swings inside a slot of width 2α on the coupling.
        self.coupling = s.add_frame("/rig/coupling", show_axes=False, position=(0.06, 0.0, SHAFT_HEIGHT_M),
                                    visible=o.backlash_rad > 0)
        self._stops: list[Any] = []
        self._build_stops(o.backlash_rad)
        self.jaw = s.add_box("/rig/shaft/jaw", color=(230, 200, 40), dimensions=(0.01, 0.008, 0.02),
                             position=(0.06, 0.0, 0.022), visible=o.backlash_rad > 0)

    def _build_stops(self, gap_rad: float) -> None:
        for stop in self._stops:
            stop.remove()
        self._stops = []
        for side in (-1, 1):
            a = side * (max(gap_rad, 0.0) + 0.06)
            self._stops.append(self.scene.add_box(
                f"/rig/coupling/stop{side:+d}", color=(60, 60, 200), dimensions=(0.012, 0.006, 0.014),
                wxyz=about_x(a), position=(0.0, -0.022 * math.sin(a), 0.022 * math.cos(a))))

    def configure(self, options: SceneOptions) -> None:
        """Show the load visuals that now apply (the student changed the load)."""
        old, self.options = self.options, options
        self.pendulum.visible = options.pendulum
        if options.pendulum_offset_rad != old.pendulum_offset_rad:
            self.pendulum.wxyz = about_x(options.pendulum_offset_rad)
        self.flywheel.visible = options.load_inertia_kg_m2 > 0
        self.coupling.visible = self.jaw.visible = options.backlash_rad > 0
        if options.backlash_rad != old.backlash_rad:
            self._build_stops(options.backlash_rad)
        hung = (options.calibration_arm_m, options.calibration_mass_kg)
        if self.weights is not None and hung != (old.calibration_arm_m, old.calibration_mass_kg):
            self._build_weights(options)

    @staticmethod
    def _arm_text(force_n: float) -> str:
        shown = round(force_n, 1) or 0.0  # no "−0.0"
        return f"arm ×{ARM_EXAGGERATION:g}: {shown:+.1f} N"

    def update(self, sample: Mapping[str, float] | None, now_s: float = 0.0,
               batch: Callable[[], ContextManager[object]] = contextlib.nullcontext) -> int:
        """Pose the rig from one sample (columns of ``LiveSession.latest()``).

        The changes go out inside ``batch()`` (the hub passes ``server.atomic``:
        one frame), which is not even entered when nothing visibly changed.
        Returns how many node properties were sent.
        """
        if sample is None:
            return 0
        changes: list[tuple[object, str, object]] = []
        # The encoder's angle, as the student's own instruments see it.
        theta = _finite(sample, "position", _finite(sample, "theta"))
        force = _finite(sample, "loadcell_force")
        if _moved(theta, self._shown_shaft):
            self._shown_shaft = theta
            changes.append((self.shaft, "wxyz", about_x(theta)))
        if self.brake is not None:
            housing = housing_angle_rad(force)
            if _moved(housing, self._shown_housing):
                self._shown_housing = housing
                changes.append((self.brake, "wxyz", about_x(housing)))
            colour = coil_colour(_finite(sample, "coil_current"))
        else:
            colour = heat_colour(_finite(sample, "load_current"), LOAD_MACHINE_MAX_A)
        if self.coupling.visible:
            # The load side lags the drive by the gap inside the backlash.
            load_side = theta - _finite(sample, "gap")
            if _moved(load_side, self._shown_coupling):
                self._shown_coupling = load_side
                changes.append((self.coupling, "wxyz", about_x(load_side)))
        if colour != self._colour:
            self._colour = colour
            changes.append((self.housing, "color", colour))
        if self.arm_label is not None and now_s >= self._label_due_s:
            self._label_due_s = now_s + _LABEL_PERIOD_S
            text = self._arm_text(force)
            if text != self._label_text:
                self._label_text = text
                changes.append((self.arm_label, "text", text))
        if changes:
            with batch():
                for handle, name, value in changes:
                    setattr(handle, name, value)
        return len(changes)
