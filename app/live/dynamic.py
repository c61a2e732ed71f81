"""The dynamic dynamometer behind the live-session API: its setup schema (SI
units, sim's defaults) and its translation to :class:`sim.dynamic.DynamicSessionConfig`.

The drive machine follows the reference, a torque demand (N·m); the load
machine, under Local Vector control (the controller section), emulates the
load section's mechanical system.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Literal

from pydantic import Field

from sim import dynamic as D
from sim.controllers.lv import LVParams
from sim.dynamic_params import DynamicParamError, DynamicRigParams, TorqueTransducerParams
from sim.lv_loads import BacklashShaftLoad, InertiaLoad, StictionLoad

from ..errors import InvalidInput
from .engines import Engine
from .waveform import BIG, SetupModel, WaveformSetup

_RIG, _LV, _TR = DynamicRigParams(), LVParams(), TorqueTransducerParams()
_DEFAULTS = {"inertia": InertiaLoad(), "backlash": BacklashShaftLoad(), "stiction": StictionLoad()}
_CONFIG = D.DynamicSessionConfig()


class LVSetup(SetupModel):
    """Local Vector control of the load machine."""

    kind: Literal["lv"] = "lv"
    speed_gain_per_s: float = Field(_LV.speed_gain_per_s, ge=0, le=BIG, description="K_ω, pulls R onto T (1/s).")
    angle_gain_per_s2: float = Field(_LV.angle_gain_per_s2, ge=0, le=BIG, description="K_θ (1/s²).")
    g_hat_factor: float = Field(_LV.g_hat_factor, gt=0.5, le=100, description="ĝ·J_rig; ≥ 1 is safe.")


def _opt(description: str) -> float | None:
    return Field(None, ge=0, le=BIG, description=description + " Unset: the load kind's default.")


class DynamicLoadSetup(SetupModel):
    """The mechanical system the load machine emulates on the drive's shaft."""

    kind: Literal["none", "inertia", "backlash", "stiction"] = "inertia"
    inertia_kg_m2: float | None = _opt("Load inertia (kg·m²).")
    friction_nm_s_per_rad: float | None = _opt("Load viscous friction (N·m·s/rad).")
    stiffness_nm_per_rad: float | None = _opt("Backlash: shaft stiffness (N·m/rad).")
    backlash_rad: float | None = _opt("Backlash: total gap (rad).")
    breakaway_torque_nm: float | None = _opt("Stiction: breakaway torque (N·m).")
    coulomb_torque_nm: float | None = _opt("Stiction: Coulomb torque (N·m).")
    stick_band_rad_s: float | None = _opt("Stiction: speed below which a sliding load sticks (rad/s).")


class DynamicSensorSetup(SetupModel):
    speed_source: Literal["ideal", "encoder"] = _RIG.speed_source
    encoder_counts_per_rev: int = Field(_RIG.encoder_counts_per_rev, ge=2, le=1 << 24)
    observer_bandwidth_rad_s: float = Field(_RIG.observer_bandwidth_rad_s, gt=0, le=BIG,
                                            description="Encoder speed observer bandwidth (rad/s).")
    transducer_noise_nm: float = Field(_TR.noise_nm, ge=0, le=BIG, description="Torque transducer noise σ (N·m).")
    transducer_quantised: bool = _TR.quantised
    transducer_bits: int = Field(_TR.bits, ge=1, le=24)


def _reference_default() -> WaveformSetup:
    # sim's default drive torque: a ±10 N·m square wave of period 2 s.
    w = _CONFIG.drive_torque
    return WaveformSetup(kind="square", offset=w.offset, amplitude=w.level - w.offset, period_s=w.period_s,
                         duty=w.duty)


class DynamicSetup(SetupModel):
    sample_period_s: float = Field(_RIG.sample_period_s, gt=0, le=0.01, description="Control period (s).")
    controller: LVSetup = LVSetup()
    reference: WaveformSetup = Field(default_factory=_reference_default,
                                     description="Drive machine torque demand (N·m).")
    load: DynamicLoadSetup = DynamicLoadSetup()
    sensors: DynamicSensorSetup = DynamicSensorSetup()


def _load(s: DynamicLoadSetup):
    if s.kind == "none":
        return None
    base = _DEFAULTS[s.kind]
    given = {k: v for k, v in s.model_dump(exclude={"kind"}).items() if v is not None and hasattr(base, k)}
    return replace(base, **given)


_FIELDS = (("lv.", "controller."), ("rig.sample_period_s", "sample_period_s"), ("rig.", "sensors."),
           ("transducer.", "sensors.transducer_"), ("load.", "load."), ("machine.", "sensors."))


def _field_of(name: str) -> str:
    for prefix, section in _FIELDS:
        if name.startswith(prefix):
            return section + name[len(prefix):] if section.endswith((".", "_")) else section
    return name


class DynamicEngine(Engine):
    rig = "dynamic"
    columns = D.COLUMNS
    setup_model = DynamicSetup
    row_arrays = ("rig", "loads", "lv", "waves", "state", "rng_state")

    def build(self, setup: DynamicSetup) -> D.DynamicSessionConfig:
        n = setup.sensors
        try:
            rig = replace(_RIG, sample_period_s=setup.sample_period_s, speed_source=n.speed_source,
                          encoder_counts_per_rev=n.encoder_counts_per_rev,
                          observer_bandwidth_rad_s=n.observer_bandwidth_rad_s,
                          transducer=replace(_TR, noise_nm=n.transducer_noise_nm, quantised=n.transducer_quantised,
                                             bits=n.transducer_bits))
            c = setup.controller
            lv = LVParams(speed_gain_per_s=c.speed_gain_per_s, angle_gain_per_s2=c.angle_gain_per_s2,
                          g_hat_factor=c.g_hat_factor)
            config = D.DynamicSessionConfig(rig=rig, drive_torque=setup.reference.to_waveform(),
                                            load=_load(setup.load), lv=lv)
            config.rig.pack()
        except DynamicParamError as exc:
            raise InvalidInput(str(exc), field=_field_of(exc.name)) from exc
        except ValueError as exc:
            raise InvalidInput(str(exc)) from exc
        return config

    def sample_period_s(self, setup: DynamicSetup) -> float:
        return setup.sample_period_s

    def new_batch(self, configs, rng):
        return D.DynamicBatch(configs, rng)

    def units(self, setup: DynamicSetup) -> dict[str, str]:
        return {c: D.UNITS.get(c, "") for c in D.COLUMNS}
