"""The hardware layer: a physical dynamometer behind its rig board, as one more backend of sim.batch.

Uses :mod:`sim` (its interface, its laws, its rig parameters) and never the
web app. ``hardware.connect(address, config)`` gives a :class:`BoardRig`;
``python -m hardware.emulator`` (or ``dynolab rig emulate``) serves a firmware
emulator to connect to. The protocol: docs/rig-protocol.md.
"""

from .board_rig import BoardRig, LoopTiming, RigStatus, connect
from .limits import SafetyLimits
from .link import BoardRefused, BoardSilent, BoardTripped, CablePulled, LinkCorrupt, LinkError, VersionMismatch

__all__ = ["BoardRefused", "BoardRig", "BoardSilent", "BoardTripped", "CablePulled", "LinkCorrupt", "LinkError",
           "LoopTiming", "RigStatus", "SafetyLimits", "VersionMismatch", "connect"]
