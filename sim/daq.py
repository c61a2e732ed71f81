"""The 12-bit DAQ (NI AT-MIO-16DE-10): ADC and DAC quantisation and clipping."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

from ._jit import kernel
from .settings.declared import Declared

#: Bipolar input ranges of the AT-MIO-16DE-10, in volts (± this value).
INPUT_RANGES_V = (10.0, 5.0, 2.5, 1.0, 0.5, 0.25, 0.1, 0.05)


@dataclass(frozen=True)
class DaqParams(Declared):
    """Converter resolution and ranges; ``enabled=False`` passes values exactly."""

    bits: int = 12
    dac_range_v: float = 10.0
    tach_range_v: float = 10.0
    loadcell_range_v: float = 5.0
    enabled: bool = True
    # Limits a session's settings bound; an oracle runs the model without them.
    open_above: ClassVar[tuple[str, ...]] = ("dac_range_v", "tach_range_v", "loadcell_range_v")

    def lsb_v(self, range_v: float) -> float:
        """One code step of a bipolar converter over ±range_v."""
        return 2.0 * range_v / 2**self.bits


@kernel
def quantise(value, range_v, bits, enabled):
    """Round to the converter's code and clip to its range (two's complement)."""
    if not enabled or math.isnan(value):
        # NaN passes through, as it does with the converters off, so the kernel's
        # finiteness check freezes the session; round(NaN) would become the most
        # negative code, a silent full-scale command.
        return value
    half = 2.0 ** (bits - 1)
    lsb = range_v / half
    code = round(value / lsb)
    if code > half - 1.0:
        code = half - 1.0
    elif code < -half:
        code = -half
    return code * lsb
