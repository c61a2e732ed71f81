"""What a live session's setup means for its picture: which load visuals apply."""

from __future__ import annotations

from typing import Any

from .scene import SceneOptions


def _get(obj: Any, *path: str, default: Any = None) -> Any:
    for name in path:
        if obj is None:
            return default
        obj = obj.get(name) if isinstance(obj, dict) else getattr(obj, name, None)
    return default if obj is None else obj


def scene_options(session: Any) -> SceneOptions:
    """Pendulum arm if the load emulates one; load inertia and backlash on the dynamic rig."""
    setup = getattr(session, "setup", None)
    rig = getattr(session, "rig", "fractional")
    gain = float(_get(setup, "load", "pendulum", "gain_v", default=0.0))
    kind = str(_get(setup, "load", "kind", default=""))
    # A dynamic rig's load names its kind; only the backlash shaft has a gap to draw.
    backlash = float(_get(setup, "load", "backlash_rad", default=0.0))
    if rig == "dynamic" and kind and "backlash" not in kind:
        backlash = 0.0
    return SceneOptions(
        rig=rig,
        pendulum=gain != 0.0,
        pendulum_offset_rad=float(_get(setup, "load", "pendulum", "offset_rad", default=0.0)),
        load_inertia_kg_m2=float(_get(setup, "load", "inertia_kg_m2", default=0.0)) if rig == "dynamic" else 0.0,
        backlash_rad=backlash,
    )


def is_gone(session: Any) -> bool:
    """The session was deleted: its view server should stop."""
    return bool(getattr(session, "deleted", False)) or getattr(session, "status", None) == "deleted"
