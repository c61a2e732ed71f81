"""An honest student works the measured tasks over the REST API, from their own recording, and passes.

Each opens a lab session (their variant, the lab's fixes, the rig's noise and quantisation on), runs the
experiment the sheet describes, downloads the recording's CSV, computes the answer with a textbook
method — K from the steady speed, τ from the 63 % crossing; the tap's ring from a damped-sine fit; a
period, a count and a code read off the samples for the closed-form answers — and submits. Three
students, so an answer is shown to hold across variants; the runs are short (a 16 s step is the
longest) to keep the suite bounded.
"""

from __future__ import annotations

import io
import math
from pathlib import Path

import numpy as np
import pytest

from sim import metrics as M
from sim.rigs import RIGS
from sim.settings import flatten

HERE = Path(__file__).resolve().parent
from tests.conftest import load_helper  # noqa: E402

H = load_helper("grading_helpers", HERE / "grading_helpers.py")

SERVER_SETTINGS = {"grading_workers": 1}
LABS = ("system_id", "loadcell_calibration", "sampling")
STUDENTS = ("hana", "ivo", "jun-3")
STEP_V, STEP_START_S, STEADY_FROM_S = 3.0, 0.5, 14.0


@pytest.fixture(scope="module")
def course(sqlite_server):
    _, teacher = sqlite_server.user_client("instructor", "honest", "t")
    for lab in LABS:
        assert teacher.post(f"/labs/{lab}/publish", json={"course": "honest"}).status_code == 200
    clients = {name: sqlite_server.user_client("student", "honest", name)[1] for name in STUDENTS}
    yield clients
    for c in (teacher, *clients.values()):
        c.close()


def _columns(csv_text: str) -> dict[str, np.ndarray]:
    """The recording's columns by name (units dropped), from its first segment."""
    rows = [line for line in csv_text.splitlines() if line and not line.startswith("#")]
    names = [h.split(" [")[0] for h in rows[0].split(",")]
    data = np.loadtxt(io.StringIO("\n".join(rows[1:])), delimiter=",", ndmin=2)
    cols = {n: data[:, i] for i, n in enumerate(names)}
    first = cols["segment"] == cols["segment"][0]
    return {n: c[first] for n, c in cols.items()}


def _record(client, wait_for, lab: str, setup: dict, samples: int) -> tuple[str, dict[str, np.ndarray], dict]:
    """(session id, the recording's columns, the bench's settings, flat) of one run of ``samples`` samples."""
    r = client.post("/sessions", json={"rig": "fractional", "lab": lab})
    assert r.status_code == 201, r.text
    sid = r.json()["id"]
    r = client.patch(f"/sessions/{sid}", json={"setup": setup, "action": "run"})
    assert r.status_code == 200, r.text
    wait_for(lambda: client.get(f"/sessions/{sid}").json()["samples"] >= samples, timeout=120)
    assert client.patch(f"/sessions/{sid}", json={"action": "stop"}).status_code == 200
    bench = flatten(client.get(f"/sessions/{sid}").json()["setup"], RIGS["fractional"].settings.paths)
    csv = client.get(f"/sessions/{sid}/recording.csv")
    assert csv.status_code == 200, csv.text[:200]
    return sid, _columns(csv.text), bench


def _graded(client, lab: str, task: str, answer) -> dict:
    r = H.submit(client, lab, task, answer)
    assert r.status_code == 202, r.text
    graded = H.wait_graded(client, r.json()["id"])
    assert graded["status"] == "graded", graded
    return graded


@pytest.mark.parametrize("name", STUDENTS)
def test_an_honest_student_identifies_their_motor_from_their_own_step(course, wait_for, name):
    s = course[name]
    setup = {"reference": {"kind": "step", "amplitude": STEP_V, "start_s": STEP_START_S}}
    _, rec, _ = _record(s, wait_for, "system_id", setup, 16_500)
    t, w = rec["t"], rec["velocity"]
    steady = float(np.mean(w[t > STEADY_FROM_S]))
    after = t >= STEP_START_S
    tau = float(t[after][np.argmax(w[after] >= (1 - math.exp(-1)) * steady)]) - STEP_START_S
    graded = _graded(s, "system_id", "motor", {"K": steady / STEP_V, "tau": tau})
    assert graded["score"] == 1.0, graded["checks"]


@pytest.mark.parametrize("name", STUDENTS)
def test_an_honest_student_reads_their_cells_ring_from_their_own_tap(course, wait_for, name):
    """The tap as the sheet says (a brake step, the damper off), with the cell's noise on; a window from
    the tap to 0.37 s — the one zero crossings read 12–50 % high — and a damped-sine fit of the same samples."""
    s = course[name]
    tap = {"load": {"profile": {"kind": "step", "amplitude": 3.0, "start_s": 0.02}},
           "rig": {"loadcell": {"damper": False}}}
    sid, rec, _ = _record(s, wait_for, "loadcell_calibration", tap, 4_000)
    lo, hi = 200, 3_700
    graded = _graded(s, "loadcell_calibration", "tap", {"session_id": sid, "from_index": lo, "to_index": hi})
    assert graded["score"] == 1.0, graded["checks"]
    idx = rec["index"]
    keep = (idx >= lo) & (idx < hi)
    f_hz = M.ring_frequency_hz(rec["t"][keep], rec["loadcell_force"][keep])
    graded = _graded(s, "loadcell_calibration", "natural_frequency", {"frequency_hz": f_hz})
    assert graded["score"] == 1.0, graded["checks"]


#: The sheet's weights, up and down, and how long each hangs: a few tenths of a second of a critically
#: damped housing, the first tenth dropped as it creeps onto its reading.
WEIGHTS_KG = (0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 2.5, 2.0, 1.5, 1.0, 0.5, 0.0)
HOLD_SAMPLES, SETTLE_SAMPLES = 3_000, 1_000
#: What the sheet states: the cell's 0.1 m lever and 44.5 N full scale, the conditioner's nominal 0.1 V/N,
#: the ADC's 16 bits over ±5 V, the arm's 0.15 m.
LEVER_M, FULL_SCALE_N, V_PER_N, LSB_V, ARM_M, G0 = 0.1, 44.5, 0.1, 10.0 / 2**16, 0.15, 9.80665


@pytest.mark.parametrize("name", STUDENTS)
def test_an_honest_student_calibrates_their_cell_with_dead_weights_they_hang_live(course, wait_for, name):
    """Issue 17: the shaft still, the damper on, weights hung one at a time on the running bench (a live
    PATCH each), the recording's ``calibration_torque`` column telling which weight each sample had; the
    student averages each settled hold, fits the sheet's model by least squares and submits both tasks."""
    s = course[name]
    still = {"controller": {"kind": "open_loop"}, "reference": {"kind": "constant", "amplitude": 0.0},
             "load": {"profile": {"kind": "constant", "offset": 0.0}}, "rig": {"loadcell": {"damper": True}}}
    r = s.post("/sessions", json={"rig": "fractional", "lab": "loadcell_calibration"})
    assert r.status_code == 201, r.text
    sid = r.json()["id"]
    assert s.patch(f"/sessions/{sid}", json={"setup": still, "action": "run"}).status_code == 200
    for m in WEIGHTS_KG:
        start = s.get(f"/sessions/{sid}").json()["samples"]
        r = s.patch(f"/sessions/{sid}", json={"setup": {"rig": {"calibration": {"mass_kg": m}}}})
        assert r.status_code == 200, r.text
        wait_for(lambda start=start: s.get(f"/sessions/{sid}").json()["samples"] >= start + HOLD_SAMPLES,
                 timeout=120)
    assert s.patch(f"/sessions/{sid}", json={"action": "stop"}).status_code == 200
    csv = s.get(f"/sessions/{sid}/recording.csv")
    assert csv.status_code == 200 and "calibration_torque [N·m]" in csv.text, csv.text[:300]
    rows = [line for line in csv.text.splitlines() if line and not line.startswith("#")]
    names = [h.split(" [")[0] for h in rows[0].split(",")]
    data = np.loadtxt(io.StringIO("\n".join(rows[1:])), delimiter=",", ndmin=2)
    torque, force = data[:, names.index("calibration_torque")], data[:, names.index("loadcell_force")]
    # Each hold is a run of one applied torque; the recording's torque is m·g·L to the last digit.
    edges = np.flatnonzero(np.diff(torque) != 0.0) + 1
    holds = [(torque[a], force[a + SETTLE_SAMPLES:b]) for a, b in zip(np.r_[0, edges], np.r_[edges, len(torque)],
                                                                      strict=True)]
    holds = [(t, f) for t, f in holds if len(f) >= 500]
    applied = np.array([t for t, _ in holds])
    assert applied.max() == pytest.approx(3.0 * G0 * ARM_M, rel=1e-9)
    reading = np.array([f.mean() for _, f in holds])
    peak = int(np.argmax(applied))
    branch = np.array([0.0 if i == 0 else -1.0 if i <= peak else 1.0 for i in range(len(holds))])
    f_cell = applied / LEVER_M
    basis = np.column_stack([np.ones_like(f_cell), f_cell, f_cell * (1 - f_cell / FULL_SCALE_N), branch / 2])
    (a0, a1, a2, a3), *_ = np.linalg.lstsq(basis, reading, rcond=None)
    cell = {"gain_error_pct": 100 * (a1 - 1), "offset_v": a0 * V_PER_N,
            "nonlinearity_pct_fs": 100 * a2 / (4 * a1), "hysteresis_pct_fs": 100 * a3 / a1 / FULL_SCALE_N}
    graded = _graded(s, "loadcell_calibration", "cell", cell)
    assert graded["score"] == 1.0, (cell, graded["checks"])
    counts = reading * V_PER_N / LSB_V
    slope, intercept = np.polyfit(counts, applied, 1)
    line = {"gain_nm_per_count": slope, "offset_counts": -intercept / slope, "oz_in_per_count": slope * 141.612}
    graded = _graded(s, "loadcell_calibration", "calibration", line)
    assert graded["score"] == 1.0, (line, graded["checks"])


def _smallest_step(x: np.ndarray) -> float:
    """One code of a quantised signal: the smallest gap between the distinct values it took."""
    gaps = np.diff(np.unique(x))
    return float(np.min(gaps[gaps > 1e-12]))


@pytest.mark.parametrize("name", STUDENTS)
def test_an_honest_student_measures_their_bench_and_works_the_closed_form_answers(course, wait_for, name):
    """The bench's own parameters are not shown (the session gives them as null) but for the control period,
    which every sample's time gives anyway: the student reads them off a recording — the period from ``t``, one
    encoder count from ``position``, one ADC code from the load cell's force and the arm as the slope of the
    brake's torque over that force under a slow sine load — then does the arithmetic; and reads where a 900 Hz
    load's ripple appears off the spectrum of the force it records."""
    s = course[name]
    # A slow sine load (0.25-0.75 N·m) sweeps the force over many codes: one steady torque of 2 V (0.05 N·m)
    # is ~3 codes of a 10-bit channel, and the arm from its quantised mean missed by up to 5 %.
    spin = {"controller": {"kind": "open_loop"}, "reference": {"kind": "constant", "amplitude": 6.0},
            "load": {"profile": {"kind": "sine", "offset": 20.0, "amplitude": 10.0, "omega_rad_s": 12.0}}}
    _, rec, bench = _record(s, wait_for, "sampling", spin, 3_000)
    # Their own arm and lines are not shown; their control period is, and it is what their samples' times say.
    assert bench["rig.loadcell.arm_m"] is None and bench["rig.encoder.lines"] is None
    period = float(np.median(np.diff(rec["t"])))
    assert period == pytest.approx(bench["rig.sample_period_s"], rel=1e-6)
    # The 900 Hz sine on the brake's load, a second of the load cell's force at the bench's period: where its
    # spectrum peaks (Hann window, zero padded, a parabola through the peak) is where the ripple appears.
    ripple = {"controller": {"kind": "open_loop"}, "reference": {"kind": "constant", "amplitude": 0.0},
              "load": {"profile": {"kind": "sine", "offset": 0.0, "amplitude": 20.0,
                                   "omega_rad_s": 2 * math.pi * 900.0}}}
    _, shaken, _ = _record(s, wait_for, "sampling", ripple, int(round(1.0 / period)))
    force = shaken["loadcell_force"][: int(round(1.0 / period))]
    x = (force - force.mean()) * np.hanning(len(force))
    spectrum = np.abs(np.fft.rfft(x, 16 * len(x)))
    k = int(np.argmax(spectrum[1:-1])) + 1
    a, b, c = np.log(spectrum[k - 1:k + 2])
    alias = (k + 0.5 * (a - c) / (a - 2 * b + c)) / (16 * len(x) * period)
    count_rad = _smallest_step(rec["position"])
    resolution = count_rad / (4 * period)  # the sheet's 4-sample difference
    late = rec["t"] > 0.5
    arm_m = float(np.polyfit(rec["loadcell_force"][late], rec["brake_torque"][late], 1)[0])  # dT/dF
    lsb_nm = _smallest_step(rec["loadcell_force"]) * arm_m
    for task, answer in (("alias", {"alias_hz": alias}), ("encoder_velocity", {"resolution_rad_s": resolution}),
                         ("adc_bits", {"lsb_nm": lsb_nm})):
        graded = _graded(s, "sampling", task, answer)
        assert graded["score"] == 1.0, (task, answer, graded["checks"])
