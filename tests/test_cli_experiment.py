"""`dynolab experiment` as a student or a script uses it."""

from __future__ import annotations

import csv
import json
import subprocess
import sys

import pytest

from sim.experiments import NAMES, get


def dynolab(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "app.cli", *args], capture_output=True, text=True, timeout=300)


def test_list_names_every_experiment():
    out = dynolab("experiment", "--list")
    assert out.returncode == 0
    listed = [line.split()[0] for line in out.stdout.splitlines()]
    assert listed == list(NAMES)


def test_params_prints_every_parameter_with_default_and_unit_as_json():
    out = dynolab("experiment", "afc", "--params")
    assert out.returncode == 0
    params = json.loads(out.stdout)
    for key in ("duration", "rig.sample_period_s", "seed", "setpoint", "disturbance.offset", "disturbance.amplitude",
                "disturbance.omega", "afc.gain"):
        assert {"default", "unit", "description"} <= set(params[key])
    assert params["setpoint"] == {**params["setpoint"], "default": 6.0, "unit": "rad/s"}


@pytest.mark.parametrize("name,keys", [
    ("rc", ("reference.period", "disturbance.period", "rc.period")),
    ("acfc", ("friction.a", "friction.b", "friction.c", "square.period", "square.amplitude")),
    ("spalc", ("spalc.gain", "reference.period")),
    ("smc", ("smc.a1", "smc.k")),
])
def test_each_experiment_has_the_keys_the_issue_names(name, keys):
    assert set(keys) <= set(get(name).defaults())


def test_run_prints_a_table_and_writes_one_csv_per_variant_and_a_figure(tmp_path):
    out = dynolab("experiment", "afc", "--set", "duration=20", "--set", "disturbance.omega=3",
                  "--csv", str(tmp_path / "csv"), "--plot", str(tmp_path / "afc.png"))
    assert out.returncode == 0, out.stderr
    assert "baseline" in out.stdout and "afc" in out.stdout
    files = sorted(p.name for p in (tmp_path / "csv").iterdir())
    assert files == ["afc.csv", "baseline.csv"]
    with open(tmp_path / "csv" / "afc.csv") as fh:
        rows = list(csv.reader(fh))
    header = rows[0]
    for col in ("t [s]", "reference [rad/s]", "velocity [rad/s]", "control [V]", "error [rad/s]", "theta1 [V]",
                "theta2 [V]"):
        assert col in header
    assert any(h.startswith("disturbance [V") for h in header)
    assert len(rows) == 1 + 20000
    assert float(rows[-1][0]) == pytest.approx(19.999)
    png = (tmp_path / "afc.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000


def test_set_really_overrides_a_value(tmp_path):
    dynolab("experiment", "acfc", "--set", "duration=1", "--set", "square.amplitude=1.5", "--csv", str(tmp_path))
    with open(tmp_path / "acfc.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert max(float(r["reference [rad]"]) for r in rows) == 1.5


@pytest.mark.parametrize("args,needle", [
    (("experiment", "afc", "--set", "nope=1"), "nope"),
    (("experiment", "afc", "--set", "setpoint=fast"), "setpoint"),
    (("experiment", "afc", "--set", "rig.sample_period_s=-1"), "rig.sample_period_s"),
    (("experiment", "afc", "--set", "rig.brake.mode=magic"), "rig.brake.mode"),
    (("experiment", "afc", "--set", "setpoint"), "KEY=VALUE"),
    (("experiment", "warp"), "warp"),
])
def test_bad_input_gets_a_clear_error_naming_the_field(args, needle):
    out = dynolab(*args)
    assert out.returncode == 2
    assert needle in out.stderr
    assert "Traceback" not in out.stderr
