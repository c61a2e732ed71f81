"""Dynamic load emulation: the emulated rig's speed against the same drive on the real load.

The oracle is :func:`sim.dynamic.simulate_ideal` on the scenario's own
setup: what the drive would do coupled to the load the sheet asks for.
"""

from __future__ import annotations

import numpy as np

from sim.dynamic import simulate_ideal
from sim.rigs import RIGS

from ...metrics import Context, metric


@metric("emulation_rms_speed_error", "run", "rad/s", "RMS speed error")
def emulation_rms_speed_error(ctx: Context) -> float:
    tr = ctx.run()
    rig = RIGS["dynamic"]
    config = rig.config(dict(ctx.setup))
    duration = len(tr) * rig.sample_period_s(ctx.setup)
    ideal = simulate_ideal([config], duration)[0]
    n = min(len(tr), len(ideal))
    return float(np.sqrt(np.mean((tr["velocity"][:n] - ideal["velocity"][:n]) ** 2)))
