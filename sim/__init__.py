"""DynoLab's simulated dynamometers: physics, sensors, controllers, experiments.

Depends on numpy, scipy and numba only; knows nothing of the web app or labs.
"""

from .controllers import ACFCParams, AFCParams, ControllerSpec, PIDParams, RCParams, SMCParams, SPALCParams
from .fractional import COLUMNS, FractionalBatch, SessionConfig, simulate
from .loads import Friction, LoadSpec, Pendulum, StatePeriodic
from .rig_params import FractionalRigParams
from .trace import Trace
from .waveforms import Waveform

__all__ = ["ACFCParams", "AFCParams", "COLUMNS", "ControllerSpec", "FractionalBatch", "FractionalRigParams",
           "Friction", "LoadSpec", "PIDParams", "Pendulum", "RCParams", "SMCParams", "SPALCParams",
           "SessionConfig", "StatePeriodic", "Trace", "Waveform", "simulate"]
