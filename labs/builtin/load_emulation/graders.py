"""Dynamic load emulation: the emulated rig against the same drive on the real load.

The oracle is :func:`sim.rigs.dynamic.batch.simulate_ideal` on the scenario's own
setup — what the drive would do coupled to the load the sheet asks for; the
LV gains play no part in it, so it is computed once per setup and shared by
every check (and every submission) on that setup.

What the gains are for, and so what is graded: the LV update matches the
desired acceleration every period whatever the gains, so on a gentle drive a
rig with zero gains emulates well. The gains pull the rig back onto the
desired load's *trajectory* after anything throws it off — here a kick the
load machine cannot follow (it saturates). With K_ω = 0 the speed lost
during the kick is never recovered; with K_ω too low it returns too slowly;
with K_ω too high (K_ω·period of a few) the loop rings and the drive no longer
feels the inertia asked. Errors are relative to the ideal run's own scale
(its RMS speed or shaft torque), measured from ``from_s``, once the kick
has passed.
"""

from __future__ import annotations

from collections.abc import Mapping
from functools import lru_cache

import numpy as np

from sim.experiments.lv_inertia import apparent_load
from sim.rigs import RIGS
from sim.rigs.dynamic.batch import simulate_ideal
from sim.settings import Value
from sim.trace import Trace

from ...metrics import Context, metric, truth


@lru_cache(maxsize=64)
def _ideal(setup: tuple[tuple[str, Value], ...], n_steps: int) -> Trace:
    rig = RIGS["dynamic"]
    values = dict(setup)
    return simulate_ideal([rig.config(values)], n_steps * rig.sample_period_s(values))[0]


def ideal_run(ctx: Context) -> Trace:
    """The drive on the real load, sampled like the run (the LV gains left out of the cache key)."""
    setup = tuple(sorted((p, v) for p, v in ctx.setup.items() if not p.startswith("controller.lv.")))
    return _ideal(setup, len(ctx.run()))


def _relative_rms_pct(emulated: np.ndarray, ideal: np.ndarray) -> float:
    scale = float(np.sqrt(np.mean(ideal ** 2)))
    err = float(np.sqrt(np.mean((emulated - ideal) ** 2)))
    return err / scale * 100.0 if scale > 0 else float("inf")


def _after(ctx: Context, from_s: float) -> tuple[Trace, Mapping[str, np.ndarray], np.ndarray]:
    tr, ideal = ctx.run(), ideal_run(ctx)
    n = min(len(tr), len(ideal))
    keep = tr["t"][:n] >= from_s
    return tr, {c: ideal[c][:n][keep] for c in ("t", "velocity", "position", "shaft_torque")}, keep


@metric("emulation_speed_error_pct", "run", "% of the ideal's RMS speed", "Speed error")
def emulation_speed_error_pct(ctx: Context, from_s: float = 0.0) -> float:
    """RMS(ω − ω_ideal) over RMS(ω_ideal) after ``from_s``, in percent."""
    tr, ideal, keep = _after(ctx, from_s)
    return _relative_rms_pct(tr["velocity"][:len(keep)][keep], ideal["velocity"])


@metric("emulation_shaft_torque_error_pct", "run", "% of the real shaft's RMS torque", "Shaft torque error")
def emulation_shaft_torque_error_pct(ctx: Context, from_s: float = 0.0) -> float:
    """RMS of the transducer's torque (what the drive feels) minus the real shaft's, over the latter's RMS, in %."""
    tr, ideal, keep = _after(ctx, from_s)
    return _relative_rms_pct(tr["transducer_torque"][:len(keep)][keep], ideal["shaft_torque"])


@metric("emulation_angle_error_pct_of_gap", "run", "% of the gap", "Angle error")
def emulation_angle_error_pct_of_gap(ctx: Context, from_s: float = 0.0) -> float:
    """The largest |θ − θ_ideal| after ``from_s`` as a percentage of the backlash gap α."""
    tr, ideal = ctx.run(), ideal_run(ctx)
    n = min(len(tr), len(ideal))
    keep = tr["t"][:n] >= from_s
    drift = float(np.max(np.abs(tr["position"][:n][keep] - ideal["position"][:n][keep])))
    return drift / ctx.num("load.backlash.backlash_rad") * 100.0


@metric("felt_inertia_kg_m2", "run", "kg·m²", "The drive feels J =")
def felt_inertia_kg_m2(ctx: Context, from_s: float = 0.0) -> float:
    """The inertia beyond its own rotor the drive feels: least squares of the transducer's torque on [ω', ω]."""
    tr = ctx.run()
    keep = tr["t"] >= from_s
    j, _ = apparent_load(tr["t"][keep], tr["velocity"][keep], tr["transducer_torque"][keep])
    return j


@metric("emulation_recovery_time_constant_s", "run", "s", "Recovery time constant")
def emulation_recovery_time_constant_s(ctx: Context, from_s: float = 0.0, to_s: float = 1.0, high: float = 0.3,
                                       low: float = 0.03) -> float:
    """How fast the emulated speed comes back onto the desired load's, once the load machine no longer saturates:
    the time |ω − ω_ideal| takes to fall from ``high`` to ``low`` rad/s (its last crossings in [``from_s``,
    ``to_s``)) over ln(high/low), in s. In the LV loop that error decays as e^(−K_ω t), so this is 1/K_ω where the
    update keeps up; NaN if the error never rose above ``high`` or never fell below ``low``."""
    tr, ideal = ctx.run(), ideal_run(ctx)
    n = min(len(tr), len(ideal))
    t = tr["t"][:n]
    window = (t >= from_s) & (t < to_s)
    error = np.abs(tr["velocity"][:n] - ideal["velocity"][:n])[window]
    times = t[window]
    above_high, above_low = np.flatnonzero(error > high), np.flatnonzero(error > low)
    if not len(above_high) or not len(above_low) or above_low[-1] >= len(error) - 1:
        return float("nan")
    return float((times[above_low[-1]] - times[above_high[-1]]) / np.log(high / low))


# Not public: the inertia is the student's variant, hidden on their bench; a felt J within 2 % of it would say it.
@truth("asked_inertia")
def asked_inertia(ctx: Context) -> float:
    return ctx.num("load.inertia.inertia_kg_m2")
