"""The hysteresis brake (Magtrol HB-140): torque from coil current, resisting only.

Loads are asked for in motor-volt equivalents: d volts is d·k/R N·m
(k/R = 0.025 N·m/V by default), so the HB-140's rated 1 N·m is 40 V and the
motor's stall torque at the DAC's 10 V is 0.25 N·m.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim import Waveform, simulate
from sim.motor import MotorParams
from sim.rigs.fractional import params as R
from sim.rigs.fractional.brake import N_PLAYS, BrakeParams, hysteresis
from sim.rigs.fractional.params import FractionalRigParams

K = 1.52
VOLT_TO_NM = MotorParams().volt_to_nm
HB140 = BrakeParams(mode="physical")
IDEAL_BRAKE = BrakeParams(mode="physical", hysteresis_fraction=0.0)


def test_rated_point_is_one_newton_metre_at_253_milliamps():
    assert HB140.torque_per_amp == pytest.approx(1.00 / 0.253)
    assert pytest.approx(0.05 / 2.0) == VOLT_TO_NM
    assert HB140.hysteresis_width_nm == pytest.approx(0.05)


def test_asking_for_the_rated_torque_drives_the_coil_to_its_rated_current(quiet_rig, open_loop):
    tr = simulate(open_loop(0.0, quiet_rig(brake=HB140), load=1.0 / VOLT_TO_NM), duration_s=0.6)
    # 253 mA × 95 Ω is 24.04 V, a hair over the 24 V supply the coil is limited to.
    assert tr["coil_current"][-1] == pytest.approx(0.253, rel=2e-3)
    assert tr["coil_current"][-1] == pytest.approx(24.0 / 95.0, rel=1e-9)


@pytest.mark.parametrize("load_v", [4.0, 6.0])
def test_torque_is_proportional_to_coil_current_and_blind_to_the_loads_sign(quiet_rig, open_loop, load_v):
    rig = quiet_rig(brake=IDEAL_BRAKE)
    ahead = simulate(open_loop(10.0, rig, load=load_v), duration_s=3.0)
    reversed_ = simulate(open_loop(10.0, rig, load=-load_v), duration_s=3.0)
    for name in ("omega", "brake_torque", "coil_current"):
        np.testing.assert_array_equal(ahead[name], reversed_[name])

    wanted_nm = load_v * VOLT_TO_NM
    current = ahead["coil_current"][-1]
    assert current == pytest.approx(wanted_nm * 0.253, rel=1e-9)
    assert ahead["brake_torque"][-1] == pytest.approx(current * IDEAL_BRAKE.torque_per_amp, rel=1e-9)
    # The shaft slips against it like a Coulomb load of load_v volts.
    assert ahead["omega"][-1] > 0
    assert ahead["disturbance"][-1] == pytest.approx(load_v, rel=1e-9)


@pytest.mark.parametrize("omega0", [10.0, -10.0])
@pytest.mark.parametrize("load_v", [4.0, -4.0])
def test_spinning_shaft_is_braked_to_rest_and_stays_exactly_at_rest(quiet_rig, open_loop, omega0, load_v):
    tr = simulate(open_loop(0.0, quiet_rig(brake=HB140), load=load_v, initial_velocity_rad_s=omega0),
                  duration_s=3.0)
    speed = np.sign(omega0) * tr["omega"]
    moving = speed > 0
    # Never accelerated: |ω| only falls, and the brake's torque always opposes ω.
    assert np.all(np.diff(speed) <= 0.0)
    assert np.all(np.sign(omega0) * tr["brake_torque"][moving] >= 0.0)
    stop = int(np.argmin(moving))
    assert 0 < stop < len(speed) - 1000
    # Held: exactly zero from the stop on, no chatter, no creep the other way.
    assert np.all(tr["omega"][stop:] == 0.0)
    assert np.all(np.diff(tr["position"][stop:]) == 0.0)


def test_spin_down_time_is_the_coulomb_viscous_closed_form(quiet_rig, open_loop):
    # ω' = −(ω + K·d)/τ with the brake a Coulomb load of d volts stops the shaft
    # at τ·ln(1 + ω₀/(K d)); the coil's lag τc, its torque's late start decayed
    # by e^(−t/τ), delays that by at most τc.
    omega0, load_v = 10.0, 4.0
    tr = simulate(open_loop(0.0, quiet_rig(brake=IDEAL_BRAKE), load=load_v, initial_velocity_rad_s=omega0),
                  duration_s=2.0)
    t_stop = tr["t"][np.argmax(tr["omega"] == 0.0)]
    ideal = 1.01 * math.log(1.0 + omega0 / (K * load_v))
    assert ideal < t_stop < ideal + IDEAL_BRAKE.coil_time_constant_s + 2e-3


def test_a_brake_cannot_push_the_shaft(quiet_rig, open_loop):
    for load_v in (3.0, -3.0):
        tr = simulate(open_loop(0.0, quiet_rig(brake=HB140), load=load_v), duration_s=2.0)
        assert np.all(tr["omega"] == 0.0)


@pytest.mark.parametrize("fraction_of_breakaway,moves", [(0.9, False), (1.1, True)])
def test_brake_holds_below_breakaway_and_slips_above(quiet_rig, open_loop, fraction_of_breakaway, moves):
    load_v = 4.0  # 0.1 N·m of holding capacity, i.e. 4 V at the motor
    volts = fraction_of_breakaway * load_v
    # The coil energises first; the motor comes on once the brake is at full torque.
    config = open_loop(Waveform.step(volts, at_s=0.3), quiet_rig(brake=IDEAL_BRAKE), load=load_v)
    tr = simulate(config, duration_s=6.0)
    if not moves:
        assert np.all(tr["omega"] == 0.0)
        # The housing reacts exactly the motor's torque k·u/R while it holds.
        assert tr["brake_torque"][-1] == pytest.approx(volts * VOLT_TO_NM, rel=1e-6)
    else:
        expected = K * (volts - load_v) * (1.0 - math.exp(-(6.0 - 0.3) / 1.01))
        assert tr["omega"][-1] == pytest.approx(expected, rel=0.01)
        assert np.all(tr["omega"] >= 0.0)


@pytest.mark.parametrize("coil_tau", [0.020, 0.005, 0.050])
def test_coil_current_follows_its_voltage_through_the_coil_lag(quiet_rig, open_loop, coil_tau):
    rig = quiet_rig(brake=BrakeParams(mode="physical", coil_time_constant_s=coil_tau))
    t_step = 0.1
    tr = simulate(open_loop(0.0, rig, load=Waveform.step(4.0, at_s=t_step)), duration_s=t_step + 10 * coil_tau)
    dt = rig.sample_period_s
    current = tr["coil_current"]
    final = 4.0 * VOLT_TO_NM / HB140.torque_per_amp
    assert current[-1] == pytest.approx(final, rel=1e-4)
    t_end = tr["t"] + dt  # the current column is the state at the end of each period
    t63 = float(np.interp(1.0 - math.exp(-1.0), current / final, t_end)) - t_step
    assert t63 == pytest.approx(coil_tau, abs=dt)


def _torque_along(brake, currents_a):
    """The brake's torque capacity (N·m) along a current history, from a demagnetised rotor, through
    the one hysteresis kernel the rig's loop also runs."""
    row = FractionalRigParams(brake=brake).pack()
    plays = np.zeros(N_PLAYS)
    return np.array([hysteresis(plays, 0, row, R.R_PI, int(row[R.R_PI_N]), float(i), row[R.R_BRAKE_K])
                     for i in currents_a])


def _sweep(*turning_points, n=200):
    """Per-unit current through the turning points, linearly, n samples a leg, as amperes of the HB-140."""
    legs = [np.linspace(a, b, n) for a, b in zip(turning_points[:-1], turning_points[1:], strict=True)]
    return np.concatenate(legs) * HB140.rated_current_a


WIDTH_NM = HB140.hysteresis_fraction * HB140.rated_torque_nm  # 0.05 N·m


def test_the_curve_from_rest_starts_at_the_origin_and_meets_the_rated_point():
    rising = _torque_along(HB140, _sweep(0.0, 1.0))
    assert rising[0] == 0.0
    # A demagnetised brake answers the first milliamps: no dead band.
    at_2p5_pct = float(np.interp(0.025, np.linspace(0.0, 1.0, 200), rising))
    assert at_2p5_pct > 0.5 * 0.025 * HB140.rated_torque_nm
    assert rising[-1] == pytest.approx(HB140.rated_torque_nm, rel=0.01)
    assert np.all(np.diff(rising) >= 0.0)


@pytest.mark.parametrize("peak,at_most", [(0.05, 0.02), (0.1, 0.05)])
def test_a_small_excursion_leaves_almost_no_residual_torque(peak, at_most):
    # The residual is what the plays narrower than the excursion keep: a
    # small command leaves a few per cent of the width, not half of it.
    residual = _torque_along(HB140, _sweep(0.0, peak, 0.0))[-1]
    assert 0.0 < residual <= at_most * WIDTH_NM


def test_a_full_swing_leaves_half_the_loop_width_as_residual_torque():
    residual = _torque_along(HB140, _sweep(0.0, 1.0, 0.0))[-1]
    assert residual == pytest.approx(0.5 * WIDTH_NM, rel=1e-9)


def test_the_major_loop_is_hysteresis_fraction_wide_at_zero_current():
    # Between ±rated current the loop crosses zero current at remanences of
    # ±w/2 (w apart) and zero torque at the coercive current ∓(w/2)/(1 + w/2).
    w = HB140.hysteresis_fraction
    from_plus = _torque_along(HB140, _sweep(0.0, 1.0, 0.0))[-1]
    from_minus = _torque_along(HB140, _sweep(0.0, 1.0, -1.0, 0.0))[-1]
    assert from_plus == pytest.approx(0.5 * WIDTH_NM, rel=1e-9)
    assert from_minus == pytest.approx(0.5 * WIDTH_NM, rel=1e-9)
    coercive = -0.5 * w / (1.0 + 0.5 * w) * HB140.rated_current_a
    assert _torque_along(HB140, np.r_[_sweep(0.0, 1.0), coercive])[-1] == pytest.approx(0.0, abs=1e-12)


def test_a_minor_loop_is_narrower_than_the_major_one():
    # Cycle 0.3 ↔ 0.7 of rated current after energising: the branches at 0.5
    # differ by less than the major loop's 0.05 N·m.
    t = _torque_along(HB140, _sweep(0.0, 0.7, 0.3, 0.7, 0.3, 0.7, 0.3))
    falling_at_half = t[-200 + 100 - 1]
    major = _torque_along(HB140, _sweep(0.0, 1.0, 0.0))[200 + 100 - 1] - \
        _torque_along(HB140, _sweep(0.0, 1.0))[100 - 1]
    rising_at_half = _torque_along(HB140, _sweep(0.0, 0.7, 0.3, 0.7, 0.3, 0.7, 0.3, 0.7))[-100 - 1]
    minor = falling_at_half - rising_at_half
    assert 0.5 * WIDTH_NM < major <= WIDTH_NM
    assert 0.0 < minor < 0.5 * major


def test_a_decaying_alternating_current_demagnetises_the_brake():
    # MAGPOWR's recipe: sweep the setting down from maximum, alternating; the
    # memory a full swing left (half the width) goes.
    peaks = [(-0.8) ** k for k in range(40)] + [0.0]
    remanent = _torque_along(HB140, _sweep(0.0, 1.0, 0.0))[-1]
    cleared = _torque_along(HB140, _sweep(0.0, *peaks))[-1]
    assert remanent == pytest.approx(0.5 * WIDTH_NM)
    assert cleared < 0.02 * remanent


def test_without_hysteresis_the_brake_is_exactly_linear():
    currents = np.random.default_rng(3).uniform(-0.3, 0.3, 500)
    np.testing.assert_array_equal(_torque_along(IDEAL_BRAKE, currents),
                                  IDEAL_BRAKE.torque_per_amp * np.abs(currents))


def test_a_polarity_reversal_loses_torque_until_the_remanence_is_overcome():
    # From +rated down through zero to −rated: the torque falls to zero at
    # about −w/2 of rated current (the remanence must be undone first), and at
    # every reversed current it is below what the same current gave on the way
    # down before the reversal, until the reversed branch meets rated torque.
    i = _sweep(0.0, 1.0, -1.0)
    t = _torque_along(HB140, i)
    leg = slice(200, 400)
    x = i[leg] / HB140.rated_current_a
    zero_at = x[np.argmin(t[leg])]
    assert zero_at == pytest.approx(-0.5 * HB140.hysteresis_fraction, abs=0.01)
    before = x > 0.0
    after = (x < 0.0) & (x > -0.95)
    same_current_before = np.interp(-x[after], x[before][::-1], t[leg][before][::-1])
    assert np.all(t[leg][after] < same_current_before)
    # Near zero the deficit is the whole loop width.
    small = after & (x > -0.04) & (x < -0.03)
    assert np.all(same_current_before[small[after]] - t[leg][small] > 0.9 * WIDTH_NM)
    assert t[-1] == pytest.approx(HB140.rated_torque_nm, rel=1e-9)


def test_the_rig_brake_rises_from_rest_and_keeps_what_the_model_says(quiet_rig, open_loop):
    # Motor flat out so the shaft always slips and the brake shows its torque;
    # the load ramps 0 → 8 V → 0 slowly against the 20 ms coil.
    load = Waveform.from_table([(0.0, 0.0), (2.0, 8.0), (4.0, 0.0), (12.0, 0.0)])
    config = open_loop(10.0, quiet_rig(brake=HB140), load=load, initial_velocity_rad_s=15.0)
    tr = simulate(config, duration_s=12.0)
    assert np.all(tr["omega"] > 0)
    # A period brakes with the capacity the coil reached by the end of the one before.
    np.testing.assert_allclose(tr["brake_torque"][1:], _torque_along(HB140, tr["coil_current"])[:-1], rtol=1e-12,
                               atol=1e-15)
    static = HB140.torque_per_amp * tr["coil_current"]
    early = (tr["t"] > 0.1) & (tr["t"] < 0.3)  # 0.4–1.2 V of load: the old play gave 0 here
    assert np.all(tr["brake_torque"][early] > 0.9 * static[early])
    # Peak 0.2 N·m (a fifth of rated): a residual well under the full swing's half-width.
    residual = tr["brake_torque"][-1]
    assert tr["coil_current"][-1] < 1e-12
    assert 0.0 < residual < 0.25 * 0.5 * WIDTH_NM
    assert tr["omega"][-1] == pytest.approx(K * (10.0 - residual / VOLT_TO_NM), rel=1e-3)


def test_the_hysteresis_reach_setting_changes_the_run(quiet_rig, open_loop):
    load = Waveform.from_table([(0.0, 0.0), (1.0, 6.0), (2.0, 0.0), (3.0, 0.0)])
    runs = [simulate(open_loop(10.0, quiet_rig(brake=BrakeParams(mode="physical", hysteresis_current_fraction=r)),
                               load=load, initial_velocity_rad_s=15.0), duration_s=3.0)["brake_torque"][-1]
            for r in (0.1, 0.5)]
    # Peak 0.15 of rated current: plays of reach 0.1 all open up (residual near half the width),
    # plays of reach 0.5 mostly do not.
    assert runs[0] > 3.0 * runs[1] > 0.0


def test_a_warm_coil_under_voltage_drive_gives_less_torque(quiet_rig, open_loop):
    # Copper +0.39 %/K: at 75 °C the coil is 19.5 % above its rated 95 Ω, the
    # rig's software still asks for volts at 95 Ω, so the current (and, on the
    # linear brake, the torque) falls to 1/1.195 of what was asked, and L/R with it.
    warm = BrakeParams(mode="physical", hysteresis_fraction=0.0, coil_temperature_c=75.0)
    assert warm.coil_resistance_hot_ohm == pytest.approx(95.0 * 1.195)
    load = Waveform.step(4.0, at_s=0.1)
    cold_tr = simulate(open_loop(10.0, quiet_rig(brake=IDEAL_BRAKE), load=load, initial_velocity_rad_s=15.0), 0.6)
    warm_tr = simulate(open_loop(10.0, quiet_rig(brake=warm), load=load, initial_velocity_rad_s=15.0), 0.6)
    assert warm_tr["coil_current"][-1] == pytest.approx(cold_tr["coil_current"][-1] / 1.195, rel=1e-6)
    assert warm_tr["brake_torque"][-1] == pytest.approx(4.0 * VOLT_TO_NM / 1.195, rel=1e-4)
    assert warm.coil_pole(1e-3) == pytest.approx(math.exp(-1e-3 * 1.195 / 0.020))


def test_drag_is_inside_the_identified_plant_not_added_again(quiet_rig, open_loop):
    drag = HB140.drag_nm_s_per_rad
    assert drag == pytest.approx(4.94e-3 / (1000.0 * 2.0 * math.pi / 60.0))
    # The identified friction b includes the brake's drag (the paper identified
    # the plant with the brake on the shaft), so it is at least that large …
    assert MotorParams().viscous_nm_s_per_rad > drag
    # … and an idle physical brake leaves the open-loop gain exactly K.
    tr = simulate(open_loop(3.0, quiet_rig(brake=HB140)), duration_s=12.0)
    assert tr["omega"][-1] == pytest.approx(K * 3.0, rel=1e-5)
    assert np.all(tr["brake_torque"] == 0.0)


def test_emulated_load_is_signed_and_can_push_the_shaft(quiet_rig, open_loop):
    rig = quiet_rig()  # emulated is the default mode
    pushed = simulate(open_loop(0.0, rig, load=-3.0), duration_s=12.0)
    assert pushed["omega"][-1] == pytest.approx(K * 3.0, rel=1e-4)
    # A positive load with the motor off drives the shaft backwards: no real brake does that.
    backwards = simulate(open_loop(0.0, rig, load=3.0), duration_s=12.0)
    assert backwards["omega"][-1] == pytest.approx(-K * 3.0, rel=1e-4)
    # d volts of load is exactly d volts off the motor's input at steady state.
    loaded = simulate(open_loop(5.0, rig, load=2.0), duration_s=12.0)
    assert loaded["omega"][-1] == pytest.approx(K * (5.0 - 2.0), rel=1e-4)
    np.testing.assert_array_equal(loaded["disturbance"], 2.0)


def test_bad_brake_parameters_name_the_field():
    with pytest.raises(ValueError, match="brake.mode"):
        BrakeParams(mode="magnetic")
    with pytest.raises(ValueError, match="hysteresis_fraction"):
        BrakeParams(hysteresis_fraction=1.0)
    with pytest.raises(ValueError, match="hysteresis_current_fraction"):
        BrakeParams(hysteresis_current_fraction=0.0)
    # Plays reaching 0.1 of rated current can make a loop at most 0.105 wide and still meet the rated point.
    with pytest.raises(ValueError, match="hysteresis_fraction"):
        BrakeParams(hysteresis_fraction=0.2, hysteresis_current_fraction=0.1)


def test_a_bigger_brake_adds_its_extra_drag_and_rotor_inertia(quiet_rig, open_loop):
    # HB-450: drag 14.1 mN·m at 1000 rpm, rotor 7.5 kg·cm², against the HB-140's.
    hb450 = BrakeParams(mode="physical", rated_torque_nm=3.2, rated_current_a=0.442, coil_resistance_ohm=50.0,
                        drag_nm_at_1000rpm=14.1e-3, rotor_inertia_kg_m2=7.5e-4)
    motor = MotorParams()
    extra_b, extra_j = hb450.beyond_identified()
    assert extra_b == pytest.approx((14.1e-3 - 4.94e-3) / (1000.0 * 2.0 * math.pi / 60.0))
    assert extra_j == pytest.approx(7.5e-4 - 1.03e-4)
    k, r = motor.torque_const_nm_per_a, motor.resistance_ohm
    gain = k / (r * (motor.viscous_nm_s_per_rad + extra_b) + k * k)  # DC gain of (Ls+R)(Js+b)+k²
    tr = simulate(open_loop(3.0, quiet_rig(brake=hb450)), duration_s=15.0)
    assert gain < K
    assert tr["omega"][-1] == pytest.approx(gain * 3.0, rel=1e-4)
