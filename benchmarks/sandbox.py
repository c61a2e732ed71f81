"""What running a student's controller in the sandbox costs, against calling it in this process.

- ``launch``: starting a sandbox (the whole launcher chain, the runner
  loading a trivial controller, answering ready) and closing it, median of
  a few; with ``import numpy`` in the code as a second figure; a bare
  ``python -I -S -c pass`` of the same interpreter beside them.
- ``ipc``: one lock-step round trip (K scenarios' measurements out, K volts
  back) with a controller that returns 0.0, for K = 1, 8, 32: the protocol's
  own cost per message and per scenario-step; watching the shared page (the
  default on x86) and with watching off (every message rings the doorbell
  pipe: what a machine other than x86 gets).
- ``grade_60s``: one 60 s, 1 kHz code submission (the PI of
  pid_tuning/speed_code) driving K = 1, 8, 32 scenarios of the fractional
  rig through :class:`sim.rigs.fractional.stepwise.FractionalStepper`, the plant in this
  process: sandboxed, and the same code called in-process
  (:class:`sandbox.TrustedController`) in the same run, alternating, best
  of three each; ``ratio`` is sandboxed / in-process (target ≤ 1.5), per
  scenario too; ``identical_runs``: the sandboxed rows equal the in-process
  ones bit for bit.
- ``grade_60s_no_core_to_spare``: the K = 1 grade again while a busy loop
  holds one of the machine's cores (where the two sides cannot both run,
  watching finds nothing and backs off to the pipes): what a grade costs on
  a machine with no core to spare, against the in-process run beside it.

Prints one JSON object. Run: ``.venv/bin/python benchmarks/sandbox.py``
(about two minutes on an idle 2-core machine). Needs root and bubblewrap.
"""

from __future__ import annotations

import json
import os
import platform
import statistics
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

import sandbox  # noqa: E402
from labs.builtin.pid_tuning.reference import PI_CODE  # noqa: E402
from labs.code_runs import step_code  # noqa: E402
from sim.rigs import RIGS  # noqa: E402
from sim.rigs.fractional.stepwise import FractionalStepper  # noqa: E402

TRIVIAL = ("class Controller:\n    def reset(self, params):\n        pass\n\n"
           "    def step(self, t, m):\n        return 0.0\n")
PARAMS = {"sample_period_s": 1e-3, "u_min_v": -10.0, "u_max_v": 10.0}
LIMITS = sandbox.Limits(cpu_s=120, start_s=30.0, step_s=5.0)
REPEATS = 3


def _launch_ms(code: str, n: int = 7) -> float:
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        with sandbox.SandboxedController(code, [PARAMS], (-10.0, 10.0), LIMITS):
            pass
        times.append(time.perf_counter() - t0)
    return 1e3 * statistics.median(times)


def _bare_python_ms(python: str, n: int = 7) -> float:
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        subprocess.run([python, "-I", "-S", "-c", "pass"], check=True)
        times.append(time.perf_counter() - t0)
    return 1e3 * statistics.median(times)


def _round_trip_s(k: int, n: int, config: sandbox.SandboxConfig) -> float:
    meas = np.zeros((k, len(sandbox.FIELDS)))
    with sandbox.SandboxedController(TRIVIAL, [PARAMS] * k, (-10.0, 10.0), LIMITS, config=config) as c:
        for _ in range(200):
            c.step(meas)
        t0 = time.perf_counter()
        for _ in range(n):
            c.step(meas)
        return (time.perf_counter() - t0) / n


def _ipc_us(k: int, config: sandbox.SandboxConfig, n: int = 20_000) -> dict[str, float]:
    meas = np.zeros((k, len(sandbox.FIELDS)))
    watched = _round_trip_s(k, n, replace(config, watch=True))
    rung = _round_trip_s(k, n, replace(config, watch=False))
    with sandbox.TrustedController(TRIVIAL, [PARAMS] * k, (-10.0, 10.0)) as c:
        t0 = time.perf_counter()
        for _ in range(n):
            c.step(meas)
        local = (time.perf_counter() - t0) / n
    return {"k": k, "round_trip_us": 1e6 * watched, "per_scenario_step_us": 1e6 * watched / k,
            "round_trip_rung_every_message_us": 1e6 * rung, "in_process_us": 1e6 * local}


def _configs(k: int) -> list:
    rig = RIGS["fractional"]
    base = {"rig.sample_period_s": 0.001, "rig.velocity_source": "tach", "controller.kind": "pid",
            "controller.loop": "velocity", "reference.kind": "step", "reference.amplitude": 5.0,
            "reference.start_s": 0.2}
    return [rig.config(rig.validate({**base, "reference.amplitude": 4.0 + 3.0 * i / max(1, k - 1)}))
            for i in range(k)]


def _grade(k: int, sandboxed: bool, n_steps: int = 60_000) -> tuple[float, np.ndarray]:
    stepper = FractionalStepper(_configs(k), np.random.default_rng(7))
    t0 = time.perf_counter()
    controller = sandbox.SandboxedController(PI_CODE, [PARAMS] * k, (-10.0, 10.0), LIMITS) if sandboxed \
        else sandbox.TrustedController(PI_CODE, [PARAMS] * k, (-10.0, 10.0))
    with controller:
        out = step_code(controller, stepper, n_steps)
    return time.perf_counter() - t0, out


def main() -> None:
    config = sandbox.default_config()
    sandbox.probe(config)
    _grade(1, False, 100)  # the stepper's kernels compiled before anything is timed
    report: dict = {"machine": {"python": platform.python_version(), "cpus": os.cpu_count(),
                                "loadavg_1min": os.getloadavg()[0], "sandbox_python": config.python}}
    report["launch"] = {"trivial_ms": _launch_ms(TRIVIAL), "with_numpy_ms": _launch_ms("import numpy\n" + TRIVIAL),
                        "bare_python_ms": _bare_python_ms(config.python)}
    report["ipc"] = [_ipc_us(k, config) for k in (1, 8, 32)]
    grades = []
    for k in (1, 8, 32):
        # Alternating, best of three each: the machine is shared, and a neighbour's burst hits either side.
        local, boxed = [], []
        for _ in range(REPEATS):
            local.append(_grade(k, False))
            boxed.append(_grade(k, True))
        local_s, boxed_s = min(s for s, _ in local), min(s for s, _ in boxed)
        # The same loop on the same noise: the sandbox changes the cost, never the run.
        same = all(np.array_equal(local[0][1], out, equal_nan=True) for _, out in boxed)
        grades.append({"k": k, "in_process_s": local_s, "sandboxed_s": boxed_s, "ratio": boxed_s / local_s,
                       "sandboxed_per_scenario_s": boxed_s / k, "in_process_per_scenario_s": local_s / k,
                       "identical_runs": same})
    report["grade_60s"] = grades
    # A neighbour holds a core for the length of this figure only (and dies with us if we are killed).
    hog = subprocess.Popen([sys.executable, "-c", "import time\nend = time.time() + 60\nwhile time.time() < end: pass"])
    try:
        time.sleep(0.3)
        local_s = min(_grade(1, False)[0] for _ in range(2))
        boxed_s = min(_grade(1, True)[0] for _ in range(2))
    finally:
        hog.kill()
        hog.wait()
    report["grade_60s_no_core_to_spare"] = {"k": 1, "in_process_s": local_s, "sandboxed_s": boxed_s,
                                            "ratio": boxed_s / local_s}
    report["target"] = {"ratio_at_most": 1.5,
                        "met_at_k": [g["k"] for g in grades if g["ratio"] <= 1.5]}
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
