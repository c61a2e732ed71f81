"""DynoLab's simulated dynamometers: physics, sensors, controllers, experiments.

Depends on numpy, scipy and numba only; knows nothing of the web app or labs.

One BLAS thread, set before numpy loads (OpenBLAS reads it once), for every program that steps a rig — the
server, the lab tools, the benchmarks, a notebook: the matrices here are 5×5 (a rig's discretisation at
every configure), far too small to gain from threads, and OpenBLAS's spinning threads on a shared machine
made scipy's expm 17 ms a call instead of ~50 µs (the lab audit's dead weights, 300× slower beside two other
jobs), and cost the server a POST's CPU three times over (26 → 8.5 ms a submission in a 300-POST surge).
An operator's own setting wins.
"""

import os

for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")

# ruff: noqa: E402
from .controllers import ACFCParams, AFCParams, ControllerSpec, PIDParams, RCParams, SMCParams, SPALCParams
from .rigs.fractional.batch import COLUMNS, FractionalBatch, SessionConfig, simulate
from .rigs.fractional.loads import Friction, LoadSpec, Pendulum, StatePeriodic
from .rigs.fractional.params import FractionalRigParams
from .trace import Trace
from .waveforms import Waveform

__all__ = ["ACFCParams", "AFCParams", "COLUMNS", "ControllerSpec", "FractionalBatch", "FractionalRigParams",
           "Friction", "LoadSpec", "PIDParams", "Pendulum", "RCParams", "SMCParams", "SPALCParams",
           "SessionConfig", "StatePeriodic", "Trace", "Waveform", "simulate"]
