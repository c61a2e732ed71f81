"""How fast the batched engine steps the fractional rig, against two baselines.

The workload is the ``afc`` experiment's closed loop at its defaults: PID +
AFC on the tachometer's velocity, the 12-bit DAQ, the encoder, the load
cell, sensor noise, the sinusoidal brake load ``2.5 + 2 sin 2t`` V, 1 kHz.

- ``engine``: session-steps per second of :class:`sim.FractionalBatch` for
  N = 1, 10, 100, 1000 sessions (each with its own noise stream), best of a
  few repeats into a reused output buffer; the process is pinned to one core.
- ``simulate_60s`` and ``afc_experiment_60s``: wall time of one 60 s
  ``simulate()`` and of ``get("afc").run()`` (both variants, summary
  included) against the 0.1 s target.
- ``solve_ivp``: scipy's RK45 on the continuous closed loop (PID with
  filtered derivative, AFC, plant K/(τs+1)) for 60 s, sampled at 1 kHz; and
  the same with the rig's four-state motor, whose amplifier pole makes it
  stiff, for a few seconds.
- ``python_loop``: the engine's own discrete model stepped by plain Python
  scalars (same ZOH matrices, quantisers and noise stream), which doubles
  as an oracle: its trace must match the engine's session to rounding.

Prints one JSON object. Run: ``.venv/bin/python benchmarks/sim_throughput.py``
(about half a minute once the kernels are compiled).
"""

from __future__ import annotations

import json
import math
import os
import platform
import sys
import time
from pathlib import Path

# One core and no BLAS worker threads: the kernel uses no BLAS, but scipy's
# expm (when packing a rig) would otherwise leave OpenBLAS threads spinning
# on the core being measured.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
_CPUS = sorted(os.sched_getaffinity(0))
PINNED_CPU = _CPUS[-1]
os.sched_setaffinity(0, {PINNED_CPU})

import numba  # noqa: E402
import numpy as np  # noqa: E402
import scipy  # noqa: E402
from scipy.integrate import solve_ivp  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sim.controllers import AFCParams, ControllerSpec, PIDParams  # noqa: E402
from sim.daq import quantise  # noqa: E402
from sim.encoder import measure_angle  # noqa: E402
from sim.experiments import get  # noqa: E402
from sim.motor import MotorParams  # noqa: E402
from sim.rigs.fractional import params as R  # noqa: E402
from sim.rigs.fractional.batch import COLUMNS, FractionalBatch, SessionConfig, simulate  # noqa: E402
from sim.rigs.fractional.experiment_keys import build_rig  # noqa: E402
from sim.rigs.fractional.loads import LoadSpec  # noqa: E402
from sim.rigs.fractional.params import RIG_LEN  # noqa: E402
from sim.waveforms import Waveform  # noqa: E402

DURATION_S = 60.0
SESSIONS = (1, 10, 100, 1000)
SESSION_STEPS_PER_REPEAT = 1_000_000
REPEATS = 7
TARGET_EXPERIMENT_S = 0.1
TARGET_SESSION_STEPS_PER_S = 10.0e6


def afc_config() -> SessionConfig:
    """The ``afc`` variant of the afc experiment, from its own defaults."""
    p = get("afc").defaults()
    omega = float(p["disturbance.omega"])
    pid = PIDParams(kp=float(p["pid.kp"]), ki=float(p["pid.ki"]), kd=float(p["pid.kd"]),
                    derivative_filter_rad_s=float(p["pid.filter"]))
    load = LoadSpec(profile=Waveform.sine(float(p["disturbance.amplitude"]), omega,
                                          offset=float(p["disturbance.offset"]),
                                          phase_rad=float(p["disturbance.phase"])))
    return SessionConfig(rig=build_rig(p), reference=Waveform.constant(float(p["setpoint"])), load=load,
                         controller=ControllerSpec(kind="afc", loop="velocity", pid=pid,
                                                   afc=AFCParams(omega, float(p["afc.gain"]))))


def best_of(fn, repeats: int) -> float:
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def engine_throughput(config: SessionConfig) -> dict:
    rates, steps_used = {}, {}
    for n in SESSIONS:
        steps = max(1000, SESSION_STEPS_PER_REPEAT // n)
        out = np.zeros((n, steps, len(COLUMNS)))  # touched once, so page faults are not timed
        best = math.inf
        for _ in range(REPEATS):
            batch = FractionalBatch([config] * n, np.random.default_rng(1))
            t0 = time.perf_counter()
            batch.advance(steps, out)
            best = min(best, time.perf_counter() - t0)
            assert not batch.faulted().any()
        rates[str(n)] = n * steps / best
        steps_used[str(n)] = steps
    # advance() without out= allocates the output each call; 112 MB here, so
    # the pages are new to the process and faulting them in is part of the bill.
    batch = FractionalBatch([config] * n, np.random.default_rng(1))
    fresh = best_of(lambda: batch.advance(1000), 3)
    return {"session_steps_per_s": rates, "steps_per_repeat": steps_used,
            "n1000_advance_allocating_output_session_steps_per_s": n * 1000 / fresh}


def continuous_closed_loop(stiff_motor: bool, duration_s: float, repeats: int = 3) -> dict:
    """RK45 on PID (filtered derivative on ω, anti-windup) + AFC + plant, ideal sensors."""
    p = get("afc").defaults()
    kp, ki, kd, nf = (float(p[k]) for k in ("pid.kp", "pid.ki", "pid.kd", "pid.filter"))
    w1, g, ref = float(p["disturbance.omega"]), float(p["afc.gain"]), float(p["setpoint"])
    d0, d1, ph = (float(p[k]) for k in ("disturbance.offset", "disturbance.amplitude", "disturbance.phase"))
    u_min, u_max = PIDParams().u_min_v, PIDParams().u_max_v
    motor = MotorParams()
    a_m, b_m = motor.state_space()
    k_gain, tau = motor.gain_rad_s_per_v, motor.time_constant_s
    n_plant = 4 if stiff_motor else 1
    omega_i = 2 if stiff_motor else 0

    def rhs(t, z):
        plant, integ, dterm, th1, th2 = z[:n_plant], z[n_plant], z[n_plant + 1], z[n_plant + 2], z[n_plant + 3]
        omega = plant[omega_i]
        e = ref - omega
        c, s = math.cos(w1 * t), math.sin(w1 * t)
        raw = kp * e + integ + dterm + th1 * c + th2 * s
        u = min(max(raw, u_min), u_max)
        d = d0 + d1 * math.sin(w1 * t + ph)
        if stiff_motor:
            dplant = a_m @ plant + b_m @ np.array([u, d * motor.volt_to_nm])
        else:
            dplant = np.array([(k_gain * (u - d) - omega) / tau])
        windup = u != raw and (raw > u) == (e > 0.0)
        return np.concatenate((dplant, [0.0 if windup else ki * e,
                                        -nf * dterm - kd * nf * dplant[omega_i], g * e * c, g * e * s]))

    z0 = np.zeros(n_plant + 4)
    t_eval = np.arange(int(round(duration_s * 1000))) * 1.0e-3
    wall, sol = math.inf, None
    for _ in range(repeats):
        t0 = time.perf_counter()
        sol = solve_ivp(rhs, (0.0, t_eval[-1]), z0, method="RK45", t_eval=t_eval, rtol=1e-6, atol=1e-9)
        wall = min(wall, time.perf_counter() - t0)
    result = {"plant": "rig motor, 4 states (amplifier, armature, ω, θ)" if stiff_motor else "K/(τs+1)",
              "simulated_s": duration_s, "rtol": 1e-6, "atol": 1e-9, "wall_s": wall, "nfev": int(sol.nfev),
              "steps_equivalent_per_s": len(t_eval) / wall, "success": bool(sol.success)}
    if duration_s >= DURATION_S:  # long enough for θ to have converged: a sanity check
        result["theta_end_V"] = [float(sol.y[n_plant + 2, -1]), float(sol.y[n_plant + 3, -1])]
    return result


_MASK = (1 << 64) - 1
_GOLDEN, _M1, _M2 = 0x9E3779B97F4A7C15, 0xBF58476D1CE4E5B9, 0x94D049BB133111EB
_TWO_M53 = 1.0 / 9007199254740992.0


def _splitmix(s: int) -> tuple[int, float]:
    s = (s + _GOLDEN) & _MASK
    z = ((s ^ (s >> 30)) * _M1) & _MASK
    z = ((z ^ (z >> 27)) * _M2) & _MASK
    z ^= z >> 31
    return s, ((z >> 11) + 1) * _TWO_M53 * (1.0 - _TWO_M53)


def _normal_pair(s: int) -> tuple[int, float, float]:
    while True:
        s, u1 = _splitmix(s)
        s, u2 = _splitmix(s)
        a, b = 2.0 * u1 - 1.0, 2.0 * u2 - 1.0
        r2 = a * a + b * b
        if 0.0 < r2 < 1.0:
            break
    scale = math.sqrt(-2.0 * math.log(r2) / r2)
    return s, a * scale, b * scale


#: The columns of the laws this loop does not run (RC, ACFC, SPALC, SMC): zero while AFC runs.
_OTHER_LAWS = (0.0,) * (len(COLUMNS) - COLUMNS.index("afc.theta2") - 1)


def python_loop(config: SessionConfig, rng_state: int, n_steps: int) -> np.ndarray:
    """The engine's step for this configuration (PID+AFC, tach velocity, emulated
    brake, no delay), in plain Python floats; rows are ``COLUMNS``."""
    p = [float(v) for v in config.rig.pack()]
    assert len(p) == RIG_LEN and config.rig.velocity_source == "tach" and config.rig.brake.mode == "emulated"
    pid, afc = config.controller.pid, config.controller.afc
    (amp_d, w_d, ph_d), = config.load.profile.sines
    off_d, ref = config.load.profile.offset, config.reference.offset
    q, enc, clip = quantise.py_func, measure_angle.py_func, lambda v, lo, hi: hi if v > hi else lo if v < lo else v
    dt, bits, daq_on = p[R.R_DT], p[R.R_DAQ_BITS], p[R.R_DAQ_ON] != 0.0
    ad, bd, alc, blc = p[R.R_AD:R.R_AD + 16], p[R.R_BD:R.R_BD + 8], p[R.R_ALC:R.R_ALC + 4], p[R.R_BLC:R.R_BLC + 2]
    gain, sig_t, sig_l = p[R.R_TACH_GAIN], p[R.R_TACH_NOISE], p[R.R_LC_NOISE]
    lcg, dac, amp, v2nm, tp = p[R.R_LC_GAIN], p[R.R_DAC_RANGE], p[R.R_AMP_LIMIT], p[R.R_VOLT_TO_NM], p[R.R_TACH_POLE]
    weights = p[R.R_CAL_TORQUE]  # m g L on the housing (none hung in this workload)
    x = [0.0, 0.0, 0.0, 0.0]
    tach = phi = phidot = t = 0.0
    integ = dterm = yprev = th1 = th2 = 0.0
    started = False
    seed = rng_state
    rows = []
    for _ in range(n_steps):
        theta_m = enc(x[3], p[R.R_ENC_RES], p[R.R_ENC_ON] != 0.0)
        seed, z_t, z_l = _normal_pair(seed)
        v_m = q((tach + sig_t * z_t) * gain, p[R.R_TACH_RANGE], bits, daq_on) / gain
        force_m = q((phi * p[R.R_LC_FORCE_PER_RAD] + sig_l * z_l) * lcg, p[R.R_LC_RANGE], bits, daq_on) / lcg
        e = ref - v_m
        c1, s1 = math.cos(afc.omega_rad_s * t), math.sin(afc.omega_rad_s * t)
        ff = th1 * c1 + th2 * s1
        ga = afc.gain * dt
        th1 -= ga * -e * c1
        th2 -= ga * -e * s1
        if not started:
            yprev = v_m
        nf = pid.derivative_filter_rad_s
        dterm = (dterm - pid.kd * nf * (v_m - yprev)) / (1.0 + nf * dt)
        yprev = v_m
        raw = pid.kp * e + integ + dterm + ff
        u = clip(raw, pid.u_min_v, pid.u_max_v)
        if u == raw or (raw > u) != (e > 0.0):
            integ += pid.ki * e * dt
        started = True
        u_out = q(clip(u, -dac, dac), dac, bits, daq_on)
        u_amp = clip(u_out, -amp, amp)
        t_load = (off_d + amp_d * math.sin(w_d * t + ph_d) + 0.0) * v2nm
        x = [ad[4 * r] * x[0] + ad[4 * r + 1] * x[1] + ad[4 * r + 2] * x[2] + ad[4 * r + 3] * x[3]
             + bd[2 * r] * u_amp + bd[2 * r + 1] * t_load for r in range(4)]
        on_housing = t_load + weights
        phi, phidot = (alc[0] * phi + alc[1] * phidot + blc[0] * on_housing,
                       alc[2] * phi + alc[3] * phidot + blc[1] * on_housing)
        tach = tp * tach + (1.0 - tp) * x[2]
        rows.append((t, ref, theta_m, v_m, u_out, t_load / v2nm, e, x[3], x[2], t_load, force_m,
                     abs(t_load) / p[R.R_BRAKE_K], weights, th1, th2, *_OTHER_LAWS))
        t += dt
    return np.array(rows)


def main() -> None:
    config = afc_config()
    experiment = get("afc")
    # The first run in a process also compiles the kernels, or loads them from numba's cache.
    first_afc_run = best_of(experiment.run, 1)

    engine = engine_throughput(config)
    afc_run = best_of(experiment.run, 5)
    summary = experiment.run().summary
    sim_60 = best_of(lambda: simulate(config, DURATION_S), 7)
    backlash = get("lv-backlash")
    backlash.run()  # compile or load the dynamic rig's kernel
    lv_backlash_run = best_of(backlash.run, 5)

    ivp = continuous_closed_loop(stiff_motor=False, duration_s=DURATION_S)
    ivp_stiff = continuous_closed_loop(stiff_motor=True, duration_s=2.0, repeats=2)

    loop_steps = 20_000
    batch = FractionalBatch([config], np.random.default_rng(3))
    state = int(batch.rng_state[0])
    reference = batch.advance(loop_steps)[0]
    loop_s = best_of(lambda: python_loop(config, state, loop_steps), 3)
    mismatch = np.abs(python_loop(config, state, loop_steps) - reference)
    python = {"model": "the engine's discrete step (4-state ZOH motor, tach lag, load cell, quantisers, "
                       "encoder, SplitMix64 + polar noise) in Python floats",
              "simulated_s": loop_steps / 1000, "wall_s": loop_s, "steps_per_s": loop_steps / loop_s,
              "max_abs_diff_vs_engine": {c: float(mismatch[:, j].max()) for j, c in enumerate(COLUMNS)}}

    rate_1, rate_n = engine["session_steps_per_s"]["1"], engine["session_steps_per_s"][str(SESSIONS[-1])]
    print(json.dumps({
        "benchmark": "sim_throughput",
        "workload": "fractional rig, afc experiment defaults: PID+AFC on the tach, 12-bit DAQ, encoder, "
                    "load cell, sensor noise, load 2.5 + 2 sin 2t V, 1 kHz",
        "machine": {"cpu": platform.processor() or platform.machine(), "cpus_available": len(_CPUS),
                    "pinned_cpu": PINNED_CPU, "openblas_threads": os.environ["OPENBLAS_NUM_THREADS"],
                    "python": platform.python_version(), "numpy": np.__version__, "scipy": scipy.__version__,
                    "numba": numba.__version__},
        "method": f"best of {REPEATS} repeats (5 for the experiment), fresh batches, reused output buffer, "
                  "after a first run that compiles or loads the kernels",
        "engine": engine,
        "simulate_60s_wall_s": sim_60,
        "afc_experiment_60s_wall_s": afc_run,
        "afc_experiment_60s_first_call_in_process_s": first_afc_run,
        "lv_backlash_experiment_4s_at_100us_wall_s": lv_backlash_run,
        "afc_summary": {v: {k: round(x, 6) for k, x in row.items()} for v, row in summary.items()},
        "solve_ivp_rk45": ivp,
        "solve_ivp_rk45_stiff_motor": ivp_stiff,
        "python_loop": python,
        "ratios": {
            "engine_n1_over_solve_ivp": rate_1 / ivp["steps_equivalent_per_s"],
            "engine_n1000_over_solve_ivp": rate_n / ivp["steps_equivalent_per_s"],
            "engine_n1_over_python_loop": rate_1 / python["steps_per_s"],
            "engine_n1000_over_python_loop": rate_n / python["steps_per_s"],
        },
        "targets": {
            "afc_experiment_60s_s": {"target": TARGET_EXPERIMENT_S, "measured": afc_run,
                                     "met": afc_run <= TARGET_EXPERIMENT_S},
            "n1000_session_steps_per_s": {"target": TARGET_SESSION_STEPS_PER_S, "measured": rate_n,
                                          "met": rate_n >= TARGET_SESSION_STEPS_PER_S},
            "cores_for_1000_rigs_in_real_time": 1000 * 1000.0 / rate_n,
        },
    }, indent=2))


if __name__ == "__main__":
    main()
