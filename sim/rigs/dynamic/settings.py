"""Every setting of the dynamic dynamometer (paper 000), declared once.

``rig.*`` is :class:`DynamicRigParams` (``rig.drive.*`` the machine under
test, ``rig.load.*`` the load machine, ``rig.transducer.*``);
``controller.lv.*`` the Local Vector gains of the load machine;
``reference.*`` the drive machine's torque demand (N·m); ``load.*`` the
mechanical system the load machine emulates, one group per kind
(``load.inertia.*``, ``load.backlash.*``, ``load.stiction.*``) so each
kind keeps its own defaults.
"""

from __future__ import annotations

from collections.abc import Mapping

from ...errors import under
from ...settings import Setting, SettingSet, Value, When
from ...settings.declared import build, declare
from ...settings.waveform import SignalDefaults, check_signal, signal, signal_settings
from .batch import DynamicSessionConfig
from .loads import BacklashShaftLoad, InertiaLoad, LoadModel, StictionLoad
from .lv import LVParams
from .params import DCMachineParams, DynamicRigParams, TorqueTransducerParams

_RIG, _LV, _TR = DynamicRigParams(), LVParams(), TorqueTransducerParams()
_IN, _BL, _ST = InertiaLoad(), BacklashShaftLoad(), StictionLoad()
_DRIVE_TORQUE = DynamicSessionConfig().drive_torque
LOAD_KINDS = (("none", "None (load machine idle)"), ("inertia", "Inertia"),
              ("backlash", "Compliant shaft with backlash"), ("stiction", "Stiction"))
_MODELS: dict[str, type] = {"inertia": InertiaLoad, "backlash": BacklashShaftLoad, "stiction": StictionLoad}


def _f(path: str, default: float, label: str, description: str, unit: str, lo: float, hi: float,
       slider: tuple[float, float] | None = None, *, open_lo: bool = False, when: tuple[When, ...] = ()) -> Setting:
    return Setting(path, "float", default, label, description, unit, lo, hi, open_lo, False, slider, when=when)


def _machine(prefix: str, who: str, m: DCMachineParams) -> tuple[Setting, ...]:
    return (
        _f(f"{prefix}.resistance_ohm", m.resistance_ohm, f"{who} armature resistance", "Armature resistance R_a.",
           "Ω", 0.0, 100.0, (0.01, 1.0), open_lo=True),
        _f(f"{prefix}.inductance_h", m.inductance_h, f"{who} armature inductance", "Armature inductance L_a.", "H",
           0.0, 10.0, (1e-4, 1e-2), open_lo=True),
        _f(f"{prefix}.torque_const_nm_per_a", m.torque_const_nm_per_a, f"{who} torque constant",
           "Torque (and back-EMF) constant.", "N·m/A", 0.0, 100.0, (0.1, 5.0), open_lo=True),
        _f(f"{prefix}.current_limit_a", m.current_limit_a, f"{who} current limit",
           "The current controller never asks for more.", "A", 0.0, 1.0e4, (1.0, 100.0), open_lo=True),
        _f(f"{prefix}.bus_voltage_v", m.bus_voltage_v, f"{who} bus voltage", "What the chopper can put across "
           "the armature, either polarity.", "V", 0.0, 1.0e4, (50.0, 1000.0), open_lo=True),
        _f(f"{prefix}.inertia_kg_m2", m.inertia_kg_m2, f"{who} rotor inertia", "The rotor's share of the shaft's "
           "inertia.", "kg·m²", 0.0, 1.0e3, (0.01, 1.0), open_lo=True),
        _f(f"{prefix}.friction_nm_s_per_rad", m.friction_nm_s_per_rad, f"{who} rotor friction",
           "The rotor's viscous friction.", "N·m·s/rad", 0.0, 1.0e3, (0.0, 0.05)),
    )


RIG = (
    _f("rig.sample_period_s", _RIG.sample_period_s, "Control period", "The LV controller's period.", "s",
       1.0e-6, 1.0e-2, (2.0e-5, 1.0e-3)),
    Setting("rig.speed_source", "choice", _RIG.speed_source, "Speed measured by", "ideal: the controller sees "
            "the true angle, speed and acceleration (the paper's assumption); encoder: an observer estimates "
            "them from the quantised encoder angle.", choices=(("ideal", "Ideal"), ("encoder", "Encoder + observer"))),
    Setting("rig.encoder_counts_per_rev", "int", _RIG.encoder_counts_per_rev, "Encoder counts",
            "Counts per revolution of the absolute encoder (10-bit: 1024).", "counts/rev", 2, 1 << 24,
            slider=(64, 16384), step=1),
    _f("rig.observer_bandwidth_rad_s", _RIG.observer_bandwidth_rad_s, "Observer bandwidth",
       "Poles of the speed observer (below 0.5/period).", "rad/s", 0.0, 1.0e5, (1.0, 200.0), open_lo=True,
       when=(When("rig.speed_source", ("encoder",)),)),
    _f("rig.transducer.range_nm", _TR.range_nm, "Transducer range", "Full scale of the torque transducer.", "N·m",
       0.0, 1.0e5, (10.0, 500.0), open_lo=True),
    _f("rig.transducer.noise_nm", _TR.noise_nm, "Transducer noise", "Standard deviation of the torque "
       "transducer's noise.", "N·m", 0.0, 1.0e3, (0.0, 2.0)),
    Setting("rig.transducer.quantised", "bool", _TR.quantised, "Quantise the transducer",
            "Read the torque through an ADC of the bits below."),
    Setting("rig.transducer.bits", "int", _TR.bits, "Transducer bits", "Resolution of the torque ADC.", "bits",
            1, 24, slider=(6, 16), step=1, when=(When("rig.transducer.quantised", (True,)),)),
) + _machine("rig.drive", "Drive", _RIG.drive) + _machine("rig.load", "Load machine", _RIG.load)

CONTROLLER = (
    Setting("controller.kind", "choice", "lv", "Law", "The load machine's controller: Local Vector control.",
            choices=(("lv", "Local Vector (LV)"),)),
    _f("controller.lv.speed_gain_per_s", _LV.speed_gain_per_s, "K_ω", "Pulls the emulated speed onto the "
       "trajectory.", "1/s", 0.0, 1.0e5, (0.0, 200.0)),
    _f("controller.lv.angle_gain_per_s2", _LV.angle_gain_per_s2, "K_θ", "Pulls the emulated angle onto the "
       "trajectory.", "1/s²", 0.0, 1.0e6, (0.0, 1000.0)),
    _f("controller.lv.g_hat_factor", _LV.g_hat_factor, "ĝ·J_rig", "The controller's input gain times the rig's "
       "inertia; above 0.5 it converges, at least 1 is safe.", "", 0.5, 100.0, (0.6, 5.0), open_lo=True),
)

REFERENCE = signal_settings(
    "reference", "N·m", "drive machine's torque demand",
    SignalDefaults(kind=_DRIVE_TORQUE.kind, offset=_DRIVE_TORQUE.offset,
                   amplitude=_DRIVE_TORQUE.level - _DRIVE_TORQUE.offset, period_s=_DRIVE_TORQUE.period_s,
                   duty=_DRIVE_TORQUE.duty, level_span=50.0, valid_span=1.0e4))


def _load_kind(*kinds: str) -> tuple[When, ...]:
    return (When("load.kind", kinds),)


LOAD = (
    Setting("load.kind", "choice", "inertia", "Emulated load", "The mechanical system the load machine makes "
            "the drive feel.", choices=LOAD_KINDS),
    _f("load.inertia.inertia_kg_m2", _IN.inertia_kg_m2, "Load inertia", "The inertia the drive should feel.",
       "kg·m²", 0.0, 1.0e3, (0.0, 1.0), when=_load_kind("inertia")),
    _f("load.inertia.friction_nm_s_per_rad", _IN.friction_nm_s_per_rad, "Load friction", "Its viscous friction.",
       "N·m·s/rad", 0.0, 1.0e3, (0.0, 0.1), when=_load_kind("inertia")),
    _f("load.backlash.stiffness_nm_per_rad", _BL.stiffness_nm_per_rad, "Shaft stiffness", "Stiffness K of the "
       "compliant shaft.", "N·m/rad", 0.0, 1.0e6, (1.0, 500.0), open_lo=True, when=_load_kind("backlash")),
    _f("load.backlash.backlash_rad", _BL.backlash_rad, "Backlash", "Half the gearbox's gap, α: no torque while "
       "|θ_d − θ_L| < α, so the total play is 2α.", "rad", 0.0, 3.14, (0.0, 0.2), when=_load_kind("backlash")),
    _f("load.backlash.inertia_kg_m2", _BL.inertia_kg_m2, "Load inertia", "Inertia beyond the shaft.", "kg·m²",
       0.0, 1.0e3, (0.01, 1.0), open_lo=True, when=_load_kind("backlash")),
    _f("load.backlash.friction_nm_s_per_rad", _BL.friction_nm_s_per_rad, "Load friction", "Viscous friction "
       "beyond the shaft.", "N·m·s/rad", 0.0, 1.0e3, (0.0, 0.1), when=_load_kind("backlash")),
    _f("load.stiction.inertia_kg_m2", _ST.inertia_kg_m2, "Load inertia", "Inertia of the sticking load.",
       "kg·m²", 0.0, 1.0e3, (0.0, 1.0), when=_load_kind("stiction")),
    _f("load.stiction.friction_nm_s_per_rad", _ST.friction_nm_s_per_rad, "Load friction", "Its viscous "
       "friction.", "N·m·s/rad", 0.0, 1.0e3, (0.0, 0.1), when=_load_kind("stiction")),
    _f("load.stiction.breakaway_torque_nm", _ST.breakaway_torque_nm, "Breakaway torque", "Held while the drive "
       "torque stays below this.", "N·m", 0.0, 1.0e4, (0.0, 20.0), when=_load_kind("stiction")),
    _f("load.stiction.coulomb_torque_nm", _ST.coulomb_torque_nm, "Coulomb torque", "Resists a sliding load "
       "(at most the breakaway torque).", "N·m", 0.0, 1.0e4, (0.0, 20.0), when=_load_kind("stiction")),
    _f("load.stiction.stick_band_rad_s", _ST.stick_band_rad_s, "Stick band", "Below this speed a sliding load "
       "that loses its drive sticks.", "rad/s", 0.0, 10.0, (1e-4, 0.1), open_lo=True, when=_load_kind("stiction")),
)

SETTINGS = SettingSet(RIG + CONTROLLER + REFERENCE + LOAD, checks=(lambda v: check_signal("reference", v),))
declare(DynamicRigParams, SETTINGS, "rig")
declare(LVParams, SETTINGS, "controller.lv")
for _kind, _model in _MODELS.items():
    declare(_model, SETTINGS, f"load.{_kind}")


def rig_params(v: Mapping[str, Value]) -> DynamicRigParams:
    rig = build(DynamicRigParams, v, "rig")
    rig.pack()
    return rig


def load_model(v: Mapping[str, Value]) -> LoadModel:
    kind = str(v["load.kind"])
    if kind == "none":
        return None
    model: LoadModel = build(_MODELS[kind], v, f"load.{kind}")
    return model


def session_config(v: Mapping[str, Value]) -> DynamicSessionConfig:
    rig = rig_params(v)
    lv = build(LVParams, v, "controller.lv")
    with under("reference"):
        drive_torque = signal("reference", v)
    return DynamicSessionConfig(rig=rig, drive_torque=drive_torque, load=load_model(v), lv=lv)
