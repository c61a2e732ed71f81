"""The one error sim raises for a setting it cannot take.

Every check in sim — a setting's range, a parameter a dataclass refuses, a
cross-check between two settings, an experiment key — raises
:class:`SettingError` with the dotted path of what is at fault
(``controller.pid.kp``, ``rig.motor.gain_rad_s_per_v``). Callers pass the
path on unchanged: the API puts it in its error envelope's ``field``, the
CLI names it, a lab sheet's loader points at it.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager


class SettingError(ValueError):
    """``path`` is the dotted path of the setting; ``reason`` says what is wrong with it."""

    def __init__(self, path: str, reason: str):
        super().__init__(f"{path}: {reason}" if path else reason)
        self.path = path
        self.reason = reason

    def within(self, prefix: str) -> SettingError:
        """The same error, its path seen from one level up (``pid.kp`` → ``controller.pid.kp``)."""
        if not prefix:
            return self
        return SettingError(f"{prefix}.{self.path}" if self.path else prefix, self.reason)


@contextmanager
def under(prefix: str) -> Iterator[None]:
    """Errors raised inside name their path from ``prefix``.

    A parameter dataclass names its own fields (``gain_rad_s_per_v``); the
    code that builds it knows where it sits (``rig.motor``).
    """
    try:
        yield
    except SettingError as exc:
        raise exc.within(prefix) from exc
