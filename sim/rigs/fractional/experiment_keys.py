"""The rig keys every fractional-rig experiment shares, and the rig they build.

They are the rig's own settings (``rig.*`` of :mod:`sim.rigs.fractional.settings`),
by the same paths as in the API, a CSV preamble and a lab sheet; an
experiment only changes some defaults (SMC's rig has a slow amplifier).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ...settings import Setting, Value, number, whole
from ...trace import Trace
from . import settings as FS
from .batch import FractionalBatch, SessionConfig
from .params import FractionalRigParams

#: The papers' rig for the nonlinear experiments: an emulated (signed) brake load.
PAPER_RIG: dict[str, Value] = {"rig.brake.mode": "emulated"}


def rig_parameters(**defaults: Value) -> tuple[Setting, ...]:
    """Every ``rig.*`` setting as an experiment key; ``defaults`` by path with ``.`` as ``__``."""
    chosen = {**PAPER_RIG, **{k.replace("__", "."): v for k, v in defaults.items()}}
    unknown = set(chosen) - set(FS.SETTINGS.paths)
    if unknown:
        raise AssertionError(f"not rig settings: {sorted(unknown)}")
    return tuple(s if s.path not in chosen else s.with_default(chosen[s.path]) for s in FS.SETTINGS.under("rig"))


def build_rig(p: Mapping[str, Value]) -> FractionalRigParams:
    return FS.rig_params({s.path: p[s.path] for s in FS.SETTINGS.under("rig")})


def run_variants(configs: dict[str, SessionConfig], p: Mapping[str, Value]) -> dict[str, Trace]:
    """All variants of an experiment in one batch, sharing the seed."""
    names = list(configs)
    traces = []
    for name in names:
        # Same seed per variant: the variants differ by the controller only.
        batch = FractionalBatch([configs[name]], np.random.default_rng(whole(p, "seed")))
        traces.append(batch.run(number(p, "duration"))[0])
    return dict(zip(names, traces))


def last_periods(t: np.ndarray, period_s: float, count: int = 1) -> np.ndarray:
    """Mask of the last ``count`` whole periods of a trace."""
    end = t[-1] + (t[1] - t[0])
    return t >= end - count * period_s - 1e-9
