"""What a live session's setup means for its picture: which load visuals apply.

Read from the resolved setup (every setting by its path, defaults filled
in), never from what a request happened to send.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from sim.rigs import RIGS
from sim.settings import Value, number

from .scene import SceneOptions

#: The settings the picture reads, per rig, by their declared paths. Checked against the rigs' declarations when
#: this module loads: a renamed setting is an error at the server's start, not a load silently drawn at 0 (the
#: shape of the earlier flywheel bug).
READS: dict[str, tuple[str, ...]] = {
    "fractional": ("load.pendulum.gain_v", "load.pendulum.offset_rad", "rig.calibration.arm_m",
                   "rig.calibration.mass_kg"),
    "dynamic": ("load.kind", "load.inertia.inertia_kg_m2", "load.backlash.inertia_kg_m2",
                "load.stiction.inertia_kg_m2", "load.backlash.backlash_rad"),
}
_unknown = [f"{rig}: {p}" for rig, paths in READS.items() for p in paths if p not in RIGS[rig].settings.paths]
if _unknown:
    raise RuntimeError(f"the 3D view reads settings no rig declares: {', '.join(_unknown)}")


def _num(setup: Mapping[str, Value], path: str) -> float:
    """The number at ``path`` of a resolved setup (every declared path is in it)."""
    return number(setup, path)


def scene_options(session: Any) -> SceneOptions:
    """Pendulum arm if the load emulates one, dead weights if any hang; load inertia and backlash on the dynamic
    rig.

    A lab's hidden parameter (the student's to measure: ``session.hidden``) is drawn at its default, so the
    picture — a flywheel's radius grows with its inertia — does not give it away.
    """
    hidden: frozenset[str] = getattr(session, "hidden", frozenset())
    setup: Mapping[str, Value] = {p: (RIGS[session.rig].settings[p].default if p in hidden else v)
                                  for p, v in session.setup.items()}
    rig = session.rig
    if rig == "dynamic":
        kind = str(setup["load.kind"])
        inertia = _num(setup, f"load.{kind}.inertia_kg_m2") if kind != "none" else 0.0  # each kind's, in READS
        backlash = _num(setup, "load.backlash.backlash_rad") if kind == "backlash" else 0.0
        return SceneOptions(rig=rig, load_inertia_kg_m2=inertia, backlash_rad=backlash)
    gain = _num(setup, "load.pendulum.gain_v")
    return SceneOptions(rig=rig, pendulum=gain != 0.0, pendulum_offset_rad=_num(setup, "load.pendulum.offset_rad"),
                        calibration_arm_m=_num(setup, "rig.calibration.arm_m"),
                        calibration_mass_kg=_num(setup, "rig.calibration.mass_kg"))


def is_gone(session: Any) -> bool:
    """The session was deleted: its view server should stop."""
    return bool(getattr(session, "deleted", False)) or getattr(session, "status", None) == "deleted"
