"""Dead weights hung live through the API: the recording reads m·g·L through the cell's own gain and offset."""

from __future__ import annotations

import csv
import io

import numpy as np
import pytest

from sim.loadcell import STANDARD_GRAVITY_M_S2

ARM_M = 0.15
CELL = {"gain_error": 0.02, "offset_v": 0.03}
#: The defaults the session keeps: the cell's arm, conditioner gain and noise (docs/settings.md).
CELL_ARM_M, V_PER_N, NOISE_N = 0.1, 0.1, 0.02
#: Readings dropped after each hang while the housing settles (ζ 0.5 at 100 Hz: 3 ms time constant).
SETTLE_ROWS = 50


def _recording(text: str) -> tuple[list[str], dict[str, np.ndarray]]:
    preamble = [ln for ln in text.splitlines() if ln.startswith("#")]
    rows = list(csv.reader(io.StringIO("\n".join(ln for ln in text.splitlines() if not ln.startswith("#")))))
    names = [h.split(" [")[0] for h in rows[0]]
    data = np.array(rows[1:], dtype=float)
    return [rows[0], *preamble], {n: data[:, j] for j, n in enumerate(names)}


@pytest.fixture
def bench(sqlite_server):
    """A student's session with the motor off and a slightly miscalibrated cell, the arm fitted."""
    _, c = sqlite_server.user_client()
    setup = {"controller": {"kind": "open_loop"}, "reference": {"kind": "constant", "amplitude": 0.0},
             "rig": {"loadcell": CELL, "calibration": {"arm_m": ARM_M}}}
    r = c.post("/sessions", json={"rig": "fractional", "setup": setup, "recording": True})
    assert r.status_code in (200, 201), r.text
    sid = r.json()["id"]
    yield c, sid
    c.delete(f"/sessions/{sid}")
    c.close()


def test_hanging_weights_live_reads_m_g_l_in_the_recording(bench, wait_for):
    c, sid = bench
    masses = (0.0, 0.5, 2.0)
    assert c.patch(f"/sessions/{sid}", json={"action": "run"}).status_code == 200
    done = 0
    for m in masses:
        r = c.patch(f"/sessions/{sid}", json={"setup": {"rig": {"calibration": {"mass_kg": m}}}})
        assert r.status_code == 200, r.text
        assert r.json()["setup"]["rig"]["calibration"]["mass_kg"] == m
        done += 600
        wait_for(lambda n=done: c.get(f"/sessions/{sid}").json()["samples"] >= n, timeout=30)
    c.patch(f"/sessions/{sid}", json={"action": "stop"})
    header, rec = _recording(c.get(f"/sessions/{sid}/recording.csv").text)
    assert "calibration_torque [N·m]" in header[0]
    assert any("rig.calibration.arm_m" in line for line in header[1:]), "the preamble names the arm"
    for m in masses:
        torque = m * STANDARD_GRAVITY_M_S2 * ARM_M
        rows = np.nonzero(np.isclose(rec["calibration_torque"], torque, rtol=0, atol=1e-12))[0]
        assert rows.size >= 500, f"{m} kg: {rows.size} rows"
        force = rec["loadcell_force"][rows[SETTLE_ROWS:]]
        expected = (1 + CELL["gain_error"]) * torque / CELL_ARM_M + CELL["offset_v"] / V_PER_N
        sigma_mean = NOISE_N * (1 + CELL["gain_error"]) / np.sqrt(force.size)
        assert np.mean(force) == pytest.approx(expected, abs=5 * sigma_mean), f"{m} kg"


@pytest.mark.parametrize(("mass", "reason"), [(-0.5, "[0, 10]"), (12.0, "[0, 10]"), ("1", "number")])
def test_a_bad_mass_is_refused_naming_the_field(bench, mass, reason):
    c, sid = bench
    r = c.patch(f"/sessions/{sid}", json={"setup": {"rig": {"calibration": {"mass_kg": mass}}}})
    assert r.status_code == 422, r.text
    error = r.json()["error"]
    assert error["field"] == "rig.calibration.mass_kg" and reason in error["message"]
    assert c.get(f"/sessions/{sid}").json()["setup"]["rig"]["calibration"]["mass_kg"] == 0.0
