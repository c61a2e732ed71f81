"""The compiled loops of the dynamic dynamometer.

:func:`run` advances every session of a batch by ``n_steps`` control
periods: sample the sensors, let the LV controller choose the load
machine's torque, let both machines' current controllers choose their
armature voltages, and step the rigid shaft and both armatures exactly
(zero-order hold) over the period.

:func:`run_ideal` is the comparison the paper draws: the same drive machine
and current controller coupled to the *real* desired load, integrated
independently (RK4 on sub-steps) instead of emulated.
"""

from __future__ import annotations

import math

import numpy as np

from ..._jit import kernel
from ...daq import quantise
from ...encoder import measure_angle
from ...noise import normal
from ...waveforms import evaluate
from ...zoh import zoh_step4
from . import params as R
from .loads import (
    K_BACKLASH,
    K_NONE,
    K_STICTION,
    P_KIND,
    P_STATIC,
    Q_LEN,
    Q_STUCK,
    Q_THD,
    Q_THL,
    Q_WD,
    Q_WL,
    accelerations,
    direction,
    settle,
    shaft_torque,
    trajectory_step,
)
from .lv import V_G_HAT, behaviour, lv_update

X_ID = 0
X_IL = 1
X_W = 2
X_TH = 3
X_K = 4
X_U = 5
X_TE_PREV = 6
X_Q = 7  # the trajectory system T, Q_LEN states
X_OBS = X_Q + Q_LEN  # observer: angle, speed, acceleration bias
X_STARTED = X_OBS + 3
X_FAULT = X_STARTED + 1
N_STATES = X_FAULT + 1

COLUMNS = ("t", "drive_torque", "load_torque", "drive_current", "load_current", "drive_voltage", "load_voltage",
           "velocity", "position", "measured_velocity", "transducer_torque", "shaft_torque", "gap",
           "trajectory_velocity", "load_side_velocity", "load_command", "drive_command")
N_COLUMNS = len(COLUMNS)

Y_I = 0
Y_Q = 1  # the desired system's Q_LEN states
Y_K = Y_Q + Q_LEN
Y_FAULT = Y_K + 1
N_IDEAL_STATES = Y_FAULT + 1

IDEAL_COLUMNS = ("t", "drive_torque", "load_torque", "drive_current", "load_current", "drive_voltage", "velocity",
                 "position", "transducer_torque", "shaft_torque", "gap", "load_side_velocity", "drive_command")
N_IDEAL_COLUMNS = len(IDEAL_COLUMNS)


@kernel
def clip(x, limit):
    if x > limit:
        return limit
    if x < -limit:
        return -limit
    return x


@kernel
def current_command(pole, gain, kt, vbus, i, i_ref, omega):
    """Deadbeat armature voltage: back-EMF feedforward plus what puts the
    current on its reference one period later. The bus limit is what slows it."""
    return clip(kt * omega + (i_ref - pole * i) / gain, vbus)


@kernel
def _observe(p, x, theta_enc, i_d, i_l):
    """Correct the observer with this period's encoder angle; return (θ̂, ω̂, θ̂'')."""
    e = theta_enc - x[X_OBS]
    x[X_OBS] += p[R.R_OBS] * e
    x[X_OBS + 1] += p[R.R_OBS + 1] * e
    x[X_OBS + 2] += p[R.R_OBS + 2] * e
    w = x[X_OBS + 1]
    a = (p[R.R_KT_D] * i_d + p[R.R_KT_L] * i_l - p[R.R_F] * w) / p[R.R_J] + x[X_OBS + 2]
    return x[X_OBS], w, a


@kernel
def _predict(p, x, torque_now, torque_next):
    """Carry the estimate over the period: the deadbeat current loops ramp
    the torque from its value now to its reference, so use the mean."""
    dt = p[R.R_DT]
    w = x[X_OBS + 1]
    a = (0.5 * (torque_now + torque_next) - p[R.R_F] * w) / p[R.R_J] + x[X_OBS + 2]
    x[X_OBS] += w * dt + 0.5 * a * dt * dt
    x[X_OBS + 1] += a * dt


@kernel
def _plant_step(p, x, v_d, v_l):
    """Both armatures and the shaft (states X_ID..X_TH) over one period."""
    zoh_step4(p, R.R_AD, R.R_BD, x, v_d, v_l)


@kernel
def run(rig, loads, lv, waves, x_all, rng, n_steps, out):
    """Advance all sessions ``n_steps`` periods; one row of COLUMNS per step."""
    for i in range(x_all.shape[0]):
        p = rig[i]
        load = loads[i]
        c = lv[i]
        w = waves[i]
        x = x_all[i]
        q = x[X_Q:X_Q + Q_LEN]
        dt = p[R.R_DT]
        kt_d, kt_l = p[R.R_KT_D], p[R.R_KT_L]
        kind = int(load[P_KIND])
        emulate = kind != K_NONE
        encoder = int(p[R.R_SOURCE]) == R.S_ENCODER
        res = p[R.R_ENC_RES]
        u_max = kt_l * p[R.R_LIM_L]
        for step in range(n_steps):
            if x[X_FAULT] != 0.0:
                for col in range(N_COLUMNS):
                    out[i, step, col] = np.nan
                continue
            k = x[X_K]
            t = k * dt
            i_d, i_l, omega, theta = x[X_ID], x[X_IL], x[X_W], x[X_TH]
            accel = (kt_d * i_d + kt_l * i_l - p[R.R_F] * omega) / p[R.R_J]
            shaft_true = kt_d * i_d - p[R.R_F_DRIVE] * omega - p[R.R_J_DRIVE] * accel
            transducer = quantise(shaft_true + p[R.R_TR_NOISE] * normal(rng, i), p[R.R_TR_RANGE],
                                  p[R.R_TR_BITS], p[R.R_TR_ON] != 0.0)
            # The drive's torque as the dynamometer knows it: from its measured current.
            te = kt_d * i_d
            if encoder:
                # Centre of the count: the grey-code reading says which count, not where in it.
                theta_enc = measure_angle(theta, res, True) + 0.5 * res
                if x[X_STARTED] == 0.0:
                    x[X_OBS] = theta_enc
                    x[X_OBS + 1] = omega
                    x[X_OBS + 2] = 0.0
                theta_m, omega_m, accel_m = _observe(p, x, theta_enc, i_d, i_l)
            else:
                theta_m, omega_m, accel_m = theta, omega, accel
            if x[X_STARTED] == 0.0:
                q[Q_THD] = theta_m
                q[Q_WD] = omega_m
                q[Q_THL] = theta_m
                q[Q_WL] = omega_m
                q[Q_STUCK] = 0.0
                x[X_STARTED] = 1.0
            else:
                trajectory_step(load, q, x[X_TE_PREV], te, dt)
            x[X_TE_PREV] = te

            shaft = shaft_true
            if emulate:
                accel_r, model_shaft = behaviour(load, c, q, te, theta_m, omega_m)
                u = lv_update(x[X_U], accel_r, accel_m, c[V_G_HAT], u_max)
                if kind == K_BACKLASH:
                    shaft = model_shaft
            else:
                u = 0.0
            x[X_U] = u
            drive_cmd = evaluate(w, t)
            id_ref = clip(drive_cmd / kt_d, p[R.R_LIM_D])
            il_ref = clip(u / kt_l, p[R.R_LIM_L])
            v_d = current_command(p[R.R_POLE_D], p[R.R_GAIN_D], kt_d, p[R.R_VBUS_D], i_d, id_ref, omega_m)
            v_l = current_command(p[R.R_POLE_L], p[R.R_GAIN_L], kt_l, p[R.R_VBUS_L], i_l, il_ref, omega_m)
            if encoder:
                _predict(p, x, kt_d * i_d + kt_l * i_l, kt_d * id_ref + kt_l * il_ref)

            o = out[i, step]
            o[0] = t
            o[1] = te
            o[2] = kt_l * i_l
            o[3] = i_d
            o[4] = i_l
            o[5] = v_d
            o[6] = v_l
            o[7] = omega
            o[8] = theta
            o[9] = omega_m
            o[10] = transducer
            o[11] = shaft
            o[12] = theta_m - q[Q_THL] if kind == K_BACKLASH else 0.0
            o[13] = q[Q_WD]
            o[14] = q[Q_WL]
            o[15] = u
            o[16] = drive_cmd

            _plant_step(p, x, v_d, v_l)
            x[X_K] = k + 1.0
            if not (math.isfinite(x[X_W]) and math.isfinite(x[X_ID]) and abs(x[X_W]) < 1.0e5):
                x[X_FAULT] = 1.0


@kernel
def _ideal_derivs(load, r, ind, kt, v, i, thd, wd, thl, wl, sense, held):
    di = (v - r * i - kt * wd) / ind
    if held:
        return di, 0.0, 0.0, 0.0, 0.0
    ad, al = accelerations(load, thd, wd, thl, wl, kt * i, sense)
    return di, wd, ad, wl, al


@kernel
def _ideal_substep(load, r, ind, kt, v, y, h):
    """One RK4 step of the drive armature and the desired load, voltage held."""
    q = y[Y_Q:Y_Q + Q_LEN]
    stiction = int(load[P_KIND]) == K_STICTION
    held = False
    sense = 0.0
    if stiction:
        if q[Q_STUCK] != 0.0 and abs(kt * y[Y_I]) > load[P_STATIC]:
            q[Q_STUCK] = 0.0
        held = q[Q_STUCK] != 0.0
        if not held:
            sense = direction(load, q, kt * y[Y_I])
            if sense == 0.0:
                q[Q_WD] = 0.0
                q[Q_STUCK] = 1.0
                held = True
    y0, y1, y2, y3, y4 = y[Y_I], q[Q_THD], q[Q_WD], q[Q_THL], q[Q_WL]
    k10, k11, k12, k13, k14 = _ideal_derivs(load, r, ind, kt, v, y0, y1, y2, y3, y4, sense, held)
    g = 0.5 * h
    k20, k21, k22, k23, k24 = _ideal_derivs(load, r, ind, kt, v, y0 + g * k10, y1 + g * k11, y2 + g * k12,
                                            y3 + g * k13, y4 + g * k14, sense, held)
    k30, k31, k32, k33, k34 = _ideal_derivs(load, r, ind, kt, v, y0 + g * k20, y1 + g * k21, y2 + g * k22,
                                            y3 + g * k23, y4 + g * k24, sense, held)
    k40, k41, k42, k43, k44 = _ideal_derivs(load, r, ind, kt, v, y0 + h * k30, y1 + h * k31, y2 + h * k32,
                                            y3 + h * k33, y4 + h * k34, sense, held)
    s = h / 6.0
    y[Y_I] = y0 + s * (k10 + 2.0 * k20 + 2.0 * k30 + k40)
    q[Q_THD] = y1 + s * (k11 + 2.0 * k21 + 2.0 * k31 + k41)
    q[Q_WD] = y2 + s * (k12 + 2.0 * k22 + 2.0 * k32 + k42)
    q[Q_THL] = y3 + s * (k13 + 2.0 * k23 + 2.0 * k33 + k43)
    q[Q_WL] = y4 + s * (k14 + 2.0 * k24 + 2.0 * k34 + k44)
    if stiction and not held:
        settle(load, q, kt * y[Y_I], sense)
    elif int(load[P_KIND]) != K_BACKLASH:
        q[Q_THL] = q[Q_THD]
        q[Q_WL] = q[Q_WD]


@kernel
def run_ideal(rig, loads, waves, y_all, n_sub, n_steps, out):
    """The drive machine on the real desired load; one row of IDEAL_COLUMNS a period.

    ``load_torque`` is what a perfect dynamometer on this rig would have to
    apply for the rig to move like this: J_rig θ'' + f_rig ω − T_e.
    """
    for i in range(y_all.shape[0]):
        p = rig[i]
        load = loads[i]
        w = waves[i]
        y = y_all[i]
        q = y[Y_Q:Y_Q + Q_LEN]
        dt = p[R.R_DT]
        kt = p[R.R_KT_D]
        h = dt / n_sub
        backlash = int(load[P_KIND]) == K_BACKLASH
        stiction = int(load[P_KIND]) == K_STICTION
        for step in range(n_steps):
            if y[Y_FAULT] != 0.0:
                for col in range(N_IDEAL_COLUMNS):
                    out[i, step, col] = np.nan
                continue
            k = y[Y_K]
            t = k * dt
            cur = y[Y_I]
            te = kt * cur
            sense = direction(load, q, te)
            if stiction and (q[Q_STUCK] != 0.0 or sense == 0.0):
                ad = 0.0
            else:
                ad, _ = accelerations(load, q[Q_THD], q[Q_WD], q[Q_THL], q[Q_WL], te, sense)
            drive_cmd = evaluate(w, t)
            id_ref = clip(drive_cmd / kt, p[R.R_LIM_D])
            v = current_command(p[R.R_POLE_D], p[R.R_GAIN_D], kt, p[R.R_VBUS_D], cur, id_ref, q[Q_WD])
            shaft = shaft_torque(load, q[Q_THD], q[Q_WD], q[Q_THL], te, ad)
            needed = p[R.R_J] * ad + p[R.R_F] * q[Q_WD] - te

            o = out[i, step]
            o[0] = t
            o[1] = te
            o[2] = needed
            o[3] = cur
            o[4] = needed / p[R.R_KT_L]
            o[5] = v
            o[6] = q[Q_WD]
            o[7] = q[Q_THD]
            o[8] = shaft
            o[9] = shaft
            o[10] = q[Q_THD] - q[Q_THL] if backlash else 0.0
            o[11] = q[Q_WL]
            o[12] = drive_cmd

            for _ in range(n_sub):
                _ideal_substep(load, p[R.R_RES_D], p[R.R_IND_D], kt, v, y, h)
            y[Y_K] = k + 1.0
            if not (math.isfinite(q[Q_WD]) and math.isfinite(y[Y_I]) and abs(q[Q_WD]) < 1.0e5):
                y[Y_FAULT] = 1.0
