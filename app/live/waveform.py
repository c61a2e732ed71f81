"""The API's description of a signal of time (a reference or a load profile)."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from sim.waveforms import MAX_TABLE, Waveform

#: Bounds that keep every number the API accepts finite and far from overflow.
BIG = 1.0e6
Bounded = Annotated[float, Field(ge=-BIG, le=BIG)]


class SetupModel(BaseModel):
    """Unknown fields are refused (a typo would otherwise be ignored); numbers must be finite."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


class WaveformSetup(SetupModel):
    """``r(t) = offset + shape(t)``, in the unit of whatever the signal drives.

    constant: ``amplitude``; step: 0 before ``start_s``, ``amplitude`` after;
    square: ``amplitude`` for the first ``duty`` of each ``period_s``, else 0;
    sine: ``amplitude·sin(omega_rad_s·t + phase_rad)``; ramp:
    ``slope_per_s·(t − start_s)`` after ``start_s``; chirp: ``amplitude·sin``
    of a sweep from ``omega_rad_s`` to ``omega1_rad_s`` over ``duration_s``
    from ``start_s``; table: straight lines through ``points`` ``[t_s, value]``.
    """

    kind: Literal["constant", "step", "square", "sine", "ramp", "chirp", "table"] = "constant"
    amplitude: Bounded = Field(0.0, description="Size of the shape, in the signal's unit.")
    offset: Bounded = Field(0.0, description="Added to the shape, in the signal's unit.")
    start_s: float = Field(0.0, ge=0, le=BIG, description="Step time, ramp or chirp start (s).")
    period_s: float = Field(1.0, gt=0, le=BIG, description="Square wave period (s).")
    duty: float = Field(0.5, gt=0, lt=1, description="Square wave: fraction of the period at offset+amplitude.")
    omega_rad_s: float = Field(1.0, ge=0, le=BIG, description="Sine frequency; chirp start frequency (rad/s).")
    omega1_rad_s: float = Field(10.0, ge=0, le=BIG, description="Chirp end frequency (rad/s).")
    phase_rad: Bounded = Field(0.0, description="Sine phase (rad).")
    duration_s: float = Field(10.0, gt=0, le=BIG, description="Chirp sweep duration (s).")
    slope_per_s: Bounded = Field(0.0, description="Ramp slope, signal unit per second.")
    points: list[tuple[Annotated[float, Field(ge=0, le=BIG)], Bounded]] | None = Field(
        None, max_length=MAX_TABLE, description="Table: [[t_s, value], ...], times strictly increasing.")

    @model_validator(mode="after")
    def _table_points(self) -> WaveformSetup:
        if self.kind == "table":
            if not self.points:
                raise ValueError(f"points: a table waveform needs 1 to {MAX_TABLE} [t_s, value] points")
            times = [p[0] for p in self.points]
            if any(b <= a for a, b in zip(times, times[1:])):
                raise ValueError("points: times must increase strictly")
        return self

    def to_waveform(self) -> Waveform:
        a, o = self.amplitude, self.offset
        match self.kind:
            case "constant":
                return Waveform.constant(o + a)
            case "step":
                return Waveform.step(o + a, at_s=self.start_s, initial=o)
            case "square":
                return Waveform.square(o, o + a, self.period_s, self.duty)
            case "sine":
                return Waveform.sine(a, self.omega_rad_s, offset=o, phase_rad=self.phase_rad)
            case "ramp":
                return Waveform.ramp(self.slope_per_s, offset=o, start_s=self.start_s)
            case "chirp":
                return Waveform("chirp", offset=o, level=a, start_s=self.start_s, omega0_rad_s=self.omega_rad_s,
                                omega1_rad_s=self.omega1_rad_s, duration_s=self.duration_s)
            case _:
                return Waveform.from_table([(t, o + v) for t, v in self.points or ()])
