"""Students' own controller code, run where it can read nothing, reach nothing and forge nothing.

The student writes a class ``Controller`` with ``reset(self, params)`` and
``step(self, t, m) -> volts``; ``m`` is a :class:`Measurements` (what the
rig's sensors report, never its true state). The parent keeps the plant and
steps K scenarios in lock-step with the sandboxed code over a shared page
and two pipes (:class:`SandboxedController`, :mod:`._child` for the
protocol); it checks every value it gets back.

Uses numpy only; knows nothing of ``sim``, ``labs`` or the web app.
"""

from ._child import CLASS_NAME, FIELDS, Measurements
from .controller import MAX_CODE_BYTES, SandboxedController, TrustedController, check_code, probe
from .errors import ControllerFault, SandboxBusy, SandboxUnavailable
from .launcher import Limits, SandboxConfig, check_host, default_config

__all__ = ["CLASS_NAME", "FIELDS", "MAX_CODE_BYTES", "ControllerFault", "Limits", "Measurements", "SandboxConfig",
           "SandboxBusy", "SandboxUnavailable", "SandboxedController", "TrustedController", "check_code", "check_host",
           "default_config", "probe"]
