"""The compiled closed loop of the fractional-horsepower rig.

One call advances every session of a batch by ``n_steps`` control periods:
sample the sensors, run the session's controller on what they report, hold
the DAC output, apply the load through the brake and step the plant exactly
(zero-order hold) over the period. Sessions are independent: a session whose
state stops being finite is frozen and flagged, the others go on.

Speed (docs/performance.md): a session-step of PID+AFC with its sensors
costs about 70 ns, the same alone or among a thousand sessions. What keeps
it there, each measured:

- the loop runs without numba's reference counting (NRT): it allocates
  nothing and its caller owns every array it touches, while the atomic
  refcount updates on the row views handed to the helpers were 40 % of a
  step. The helpers on the per-step path are inlined at numba-IR level, so
  they are lowered under the loop's flags whoever compiled them first;
- one polar pair of Gaussian deviates a step feeds both noisy sensors (half
  the draws, no sincos), drawn a step ahead so that its log overlaps the
  loop-carried chain instead of lengthening it;
- per-session constants are read once per call, and load terms whose
  coefficients are zero are not evaluated.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ...controllers import row as C
from ...controllers.law import COL_AFC, COL_RC, COL_SMC, law_at, observe_at
from ...controllers.pid import clip
from ...daq import quantise
from ...encoder import measure_angle
from ...noise import normal_pair
from ...scalar import sign
from ...waveforms import evaluate
from ...zoh import zoh_step4
from . import params as R
from .brake import MODE_PHYSICAL, N_PLAYS, coil_voltage_for, hysteresis
from .loads import L_PEND_GAIN, L_SP_AMP, L_SP_OFFSET, friction, state_load

# Without NRT nothing the loop calls may allocate; numba refuses to compile
# an allocation there, so the rule cannot be broken silently.
_loop = njit(cache=True, fastmath=False, nogil=True, _nrt=False)  # type: ignore[call-overload]
_inline = njit(inline="always", fastmath=False)


def _inlined(dispatcher):
    """An IR-inlined copy of another module's kernel, for the per-step path."""
    return _inline(dispatcher.py_func)


_normal_pair = _inlined(normal_pair)
_zoh_step4 = _inlined(zoh_step4)
_hysteresis = _inlined(hysteresis)

X_VAMP = 0
X_IA = 1
X_OMEGA = 2
X_THETA = 3
X_COIL = 4
X_BRAKE = 5
X_PHI = 6
X_PHIDOT = 7
X_TACH = 8
X_STUCK = 9
X_T = 10
X_K = 11
X_UPREV = 12
X_FAULT = 13
X_LC_PLAY = 14  # the load cell's hysteresis state (N)
X_PLAYS = 15  # the brake's N_PLAYS play outputs (A); 0 after a reset: demagnetised
N_STATES = X_PLAYS + N_PLAYS

COLUMNS = ("t", "reference", "position", "velocity", "control", "disturbance", "error", "theta", "omega",
           "brake_torque", "loadcell_force", "coil_current", "calibration_torque",
           # Each controller's internal signals, named for what they hold; 0 while another law runs.
           "afc.theta1", "afc.theta2", "rc.correction", "acfc.a_hat", "acfc.z", "spalc.a_hat", "spalc.distance",
           "smc.surface")
N_COLUMNS = len(COLUMNS)


@_inline
def _linear_step(p, x, u, t_load):
    """Free shaft: x ← A_d x + B_d [u, T_load] over one period (X_VAMP..X_THETA)."""
    _zoh_step4(p, R.R_AD, R.R_BD, x, u, t_load)


@_inline
def _stuck_step(p, x, u):
    """Held shaft: only the amplifier and the armature current move."""
    a = R.R_AS
    v, i = x[X_VAMP], x[X_IA]
    x[X_VAMP] = p[a] * v + p[a + 1] * i + p[R.R_BS] * u
    x[X_IA] = p[a + 2] * v + p[a + 3] * i + p[R.R_BS + 1] * u
    x[X_OMEGA] = 0.0


@_inline
def _plant_step(p, x, u, t_active, brake_nm):
    """Advance the mechanics; return the torque the brake puts on the rotor
    (positive resisting positive rotation), which the housing feels back."""
    if brake_nm <= 0.0:
        _linear_step(p, x, u, t_active)
        return t_active
    kt, damping = p[R.R_KT], p[R.R_DAMPING]
    omega = x[X_OMEGA]
    drive = kt * x[X_IA] - damping * omega - t_active
    if x[X_STUCK] != 0.0:
        if abs(drive) <= brake_nm:
            _stuck_step(p, x, u)
            return drive
        x[X_STUCK] = 0.0
    direction = sign(omega) if omega != 0.0 else sign(drive)
    resist = brake_nm * direction
    _linear_step(p, x, u, t_active + resist)
    new = x[X_OMEGA]
    crossed = direction != 0.0 and sign(new) != direction
    if crossed or abs(new) < p[R.R_STICK_BAND]:
        # Karnopp: inside the stick band the brake holds unless the drive
        # torque exceeds its capacity; without this the sign flips each step.
        if abs(kt * x[X_IA] - t_active) <= brake_nm:
            x[X_OMEGA] = 0.0
            x[X_STUCK] = 1.0
    return resist


@_inline
def _cell_force(p, x, force):
    """What the cell's bridge reports for the spring force: hysteresis band, then the bow (N)."""
    half = 0.5 * p[R.R_LC_HYST]
    play = x[X_LC_PLAY]
    if force - half > play:
        play = force - half
    elif force + half < play:
        play = force + half
    x[X_LC_PLAY] = play
    return play + 4.0 * p[R.R_LC_NONLIN] * force * (1.0 - abs(force) / p[R.R_LC_FULL])


@_inline
def _velocity(p, x, hist, i, k, theta_m, tach_v):
    source = int(p[R.R_VEL_SOURCE])
    slot = k % R.MAX_VELOCITY_WINDOW
    hist[i, slot] = theta_m
    if source == R.V_TACH:
        return tach_v
    if source == R.V_IDEAL:
        return x[X_OMEGA]
    window = int(p[R.R_VEL_WINDOW])
    if k < window:
        window = k
    if window == 0:
        return 0.0
    past = hist[i, (k - window) % R.MAX_VELOCITY_WINDOW]
    return (theta_m - past) / (window * p[R.R_DT])


@_inline
def sense(p, x, hist, i, k, z_tach, z_lc, lc_shaped, lc_off_gain, bits, daq_on, tach_sigma, lc_sigma):
    """The instruments at the period's start: ``(theta_m, tach_v, v_m, force_m)``, SI.

    ``z_tach``, ``z_lc`` are the period's standard normal deviates; updates the
    velocity history and the load cell's hysteresis state, so once a period.
    The flags and constants after them are the row's, passed in so the loop reads them once per call, not once per step.
    """
    theta_m = measure_angle(x[X_THETA], p[R.R_ENC_RES], p[R.R_ENC_ON] != 0.0)
    gain = p[R.R_TACH_GAIN]
    tach_raw = (x[X_TACH] + tach_sigma * z_tach) * gain
    tach_v = quantise(tach_raw, p[R.R_TACH_RANGE], bits, daq_on) / gain
    v_m = _velocity(p, x, hist, i, k, theta_m, tach_v)
    force = x[X_PHI] * p[R.R_LC_FORCE_PER_RAD]
    if lc_shaped:
        force = _cell_force(p, x, force)
    lc_v = (force + lc_sigma * z_lc) * p[R.R_LC_GAIN]
    if lc_off_gain:
        lc_v = lc_v * p[R.R_LC_SCALE] + p[R.R_LC_OFFSET]
    # Read back through the nominal gain: the uncalibrated display.
    force_m = quantise(lc_v, p[R.R_LC_RANGE], bits, daq_on) / p[R.R_LC_GAIN]
    return theta_m, tach_v, v_m, force_m


@_inline
def dac_out(x, u, delay, dac, bits, daq_on):
    """The controller's command through the one-sample delay (if on) and the DAC (V)."""
    if delay:
        u_out = x[X_UPREV]
        x[X_UPREV] = u
    else:
        u_out = u
    return quantise(clip(u_out, -dac, dac), dac, bits, daq_on)


@_inline
def plant_period(p, x, lrow, load_w, t, k, u_out, theta_m, v_m, state_terms, physical, amp, coil_cmd_v):
    """Hold ``u_out`` (V at the DAC) over one period: amplifier, load through the
    brake, motor, load cell, tachometer lag, clock; flag a fault. Return the
    torque the brake put on the rotor (N·m).

    ``coil_cmd_v < 0``: the brake realises the session's load (as the rig's
    software computes it from the measured signals); ``>= 0``: the coil is
    driven with that voltage instead, through the physical brake (a board
    whose brake amplifier the server commands: :mod:`sim.rigs.fractional.stepwise`).
    """
    u_amp = clip(u_out, -amp, amp)
    if coil_cmd_v >= 0.0 or physical:
        if coil_cmd_v >= 0.0:
            coil_v = coil_cmd_v if coil_cmd_v < p[R.R_COIL_LIMIT] else p[R.R_COIL_LIMIT]
        else:
            d = evaluate(load_w, t) + friction(lrow, v_m)
            if state_terms:
                d += state_load(lrow, theta_m, v_m)
            coil_v = coil_voltage_for(d * p[R.R_VOLT_TO_NM], p[R.R_BRAKE_K], p[R.R_COIL_R], p[R.R_COIL_LIMIT])
        brake_nm = x[X_BRAKE]
        on_rotor = _plant_step(p, x, u_amp, 0.0, brake_nm)
        pole = p[R.R_COIL_POLE]
        # The coil's own, temperature-dependent resistance, not the rated one the volts were computed with.
        x[X_COIL] = pole * x[X_COIL] + (1.0 - pole) * coil_v / p[R.R_COIL_R_HOT]
        x[X_BRAKE] = _hysteresis(x, X_PLAYS, p, R.R_PI, int(p[R.R_PI_N]), x[X_COIL], p[R.R_BRAKE_K])
    else:
        d = evaluate(load_w, t) + friction(lrow, v_m)
        if state_terms:
            d += state_load(lrow, theta_m, v_m)
        t_wanted = d * p[R.R_VOLT_TO_NM]
        on_rotor = _plant_step(p, x, u_amp, t_wanted, 0.0)
        x[X_COIL] = abs(t_wanted) / p[R.R_BRAKE_K]

    alc = R.R_ALC
    phi, phidot = x[X_PHI], x[X_PHIDOT]
    # The housing feels the brake's reaction and the dead weights' m g L (sim.loadcell.CalibrationArm).
    on_housing = on_rotor + p[R.R_CAL_TORQUE]
    x[X_PHI] = p[alc] * phi + p[alc + 1] * phidot + p[R.R_BLC] * on_housing
    x[X_PHIDOT] = p[alc + 2] * phi + p[alc + 3] * phidot + p[R.R_BLC + 1] * on_housing
    tp = p[R.R_TACH_POLE]
    x[X_TACH] = tp * x[X_TACH] + (1.0 - tp) * x[X_OMEGA]
    x[X_T] = t + p[R.R_DT]
    x[X_K] = k + 1
    if not (math.isfinite(x[X_OMEGA]) and math.isfinite(x[X_THETA]) and abs(x[X_OMEGA]) < 1.0e6):
        x[X_FAULT] = 1.0
    return on_rotor


@_inline
def record(p, x, o, t, r, theta_m, v_m, u_out, e, on_rotor, force_m):
    """The period's row in COLUMNS order, controller-internal columns 0."""
    o[0] = t
    o[1] = r
    o[2] = theta_m
    o[3] = v_m
    o[4] = u_out
    o[5] = on_rotor / p[R.R_VOLT_TO_NM]
    o[6] = e
    o[7] = x[X_THETA]
    o[8] = x[X_OMEGA]
    o[9] = on_rotor
    o[10] = force_m
    o[11] = x[X_COIL]
    o[12] = p[R.R_CAL_TORQUE]
    for col in range(COL_AFC, N_COLUMNS):
        o[col] = 0.0


@_loop
def run(rig, ctrl, waves, loads, x_all, s_all, hist, mem, rng, n_steps, out):
    """Advance all sessions ``n_steps`` periods; write one row per step to out."""
    n_sessions = x_all.shape[0]
    for i in range(n_sessions):
        p = rig[i]
        c = ctrl[i]
        x = x_all[i]
        s = s_all[i]
        m = mem[i]
        ref_w = waves[i, 0]
        load_w = waves[i, 1]
        lrow = loads[i]
        dt = p[R.R_DT]
        bits = p[R.R_DAQ_BITS]
        daq_on = p[R.R_DAQ_ON] != 0.0
        kind = int(c[C.COMMON.kind])
        position_loop = int(c[C.COMMON.loop]) == C.LOOP_POSITION
        tach_sigma = p[R.R_TACH_NOISE]
        lc_sigma = p[R.R_LC_NOISE]
        noisy = tach_sigma != 0.0 or lc_sigma != 0.0
        # An ideal cell (the default) skips these, so its readings are bit for bit the plain F·g.
        lc_shaped = p[R.R_LC_HYST] != 0.0 or p[R.R_LC_NONLIN] != 0.0
        lc_off_gain = p[R.R_LC_SCALE] != 1.0 or p[R.R_LC_OFFSET] != 0.0
        # With these coefficients zero, loads.state_load is exactly 0 but still
        # costs two sines a step.
        state_terms = lrow[L_SP_OFFSET] != 0.0 or lrow[L_SP_AMP] != 0.0 or lrow[L_PEND_GAIN] != 0.0
        physical = int(p[R.R_BRAKE_MODE]) == MODE_PHYSICAL
        delay = p[R.R_DELAY] != 0.0
        dac = p[R.R_DAC_RANGE]
        amp = p[R.R_AMP_LIMIT]
        # seed: the generator state after the deviates used so far; the next
        # step's pair is drawn one step early (see below).
        seed = rng[i]
        after_next, next_tach, next_lc = _normal_pair(seed) if noisy else (seed, 0.0, 0.0)
        for step in range(n_steps):
            if x[X_FAULT] != 0.0:
                for col in range(N_COLUMNS):
                    out[i, step, col] = np.nan
                continue
            t = x[X_T]
            k = int(x[X_K])
            r = evaluate(ref_w, t)
            # One pair of deviates a step serves both noisy sensors. The next
            # step's pair is drawn now: it does not depend on the state, so
            # the CPU computes it while this step's loop-carried chain
            # (sensors → controller → DAC → plant) runs, not in front of the
            # next step's chain.
            seed = after_next
            z_tach, z_lc = next_tach, next_lc
            if noisy:
                after_next, next_tach, next_lc = _normal_pair(seed)
            theta_m, tach_v, v_m, force_m = sense(p, x, hist, i, k, z_tach, z_lc, lc_shaped, lc_off_gain, bits,
                                                  daq_on, tach_sigma, lc_sigma)
            # The control law (sim.controllers.law): the same code an external loop calls.
            u, aux1, aux2, aux_col = law_at(c, s, m, k, t, ref_w, r, theta_m, v_m, dt, kind, position_loop)
            u_out = dac_out(x, u, delay, dac, bits, daq_on)
            if kind == C.K_ACFC:
                observe_at(c, s, v_m, u_out, dt)
            on_rotor = plant_period(p, x, lrow, load_w, t, k, u_out, theta_m, v_m, state_terms, physical, amp,
                                    -1.0)
            e = r - (theta_m if position_loop else v_m)
            o = out[i, step]
            record(p, x, o, t, r, theta_m, v_m, u_out, e, on_rotor, force_m)
            if aux_col >= 0:
                o[aux_col] = aux1
                if aux_col != COL_RC and aux_col != COL_SMC:
                    o[aux_col + 1] = aux2
        # Not after_next: the pre-drawn pair is unused, so n steps in chunks
        # draw the same noise as n steps in one call.
        rng[i] = seed
