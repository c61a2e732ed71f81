"""The README's experiment table says what the code prints.

Every number in the table's third column is matched, in order, to a
summary figure (``variant.metric``), a parameter (``params:key``) or, for
the few that are part of the sentence rather than a result (``±5 %``), a
literal (``=5``). A figure agrees when it rounds to the digits shown.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import pytest

from sim import experiments

pytestmark = pytest.mark.slow

README = Path(__file__).resolve().parents[1] / "README.md"
SUPER = str.maketrans("⁰¹²³⁴⁵⁶⁷⁸⁹⁻", "0123456789-")
# A decimal, optionally ×10 to a superscript power: "0.131", "2.6×10⁻⁵", "16.9".
NUMBER = re.compile(r"(?<![\w.])(\d+(?:\.\d+)?)(?:×10([⁻]?[⁰¹²³⁴⁵⁶⁷⁸⁹]+))?")

SPEC = {
    "afc": ["params:disturbance.omega", "baseline.error_amplitude_rad_s", "afc.error_amplitude_rad_s",
            "afc.theta1_V", "afc.theta2_V", "afc.expected_theta1_V", "afc.expected_theta2_V"],
    "rc": ["baseline.last_period_rms_error_rad", "rc-wc4.last_period_rms_error_rad",
           "rc-wc8.last_period_rms_error_rad", "rc-wc16.last_period_rms_error_rad",
           "rc-wc4.max_qS", "rc-wc8.max_qS", "rc-wc16.max_qS"],
    # "between 2a and 3a": the two multipliers; the claim itself is checked below.
    "acfc": ["baseline.end_error_mean_rad", "acfc.end_error_mean_rad", "acfc.a_hat_final_V", "=2", "=3"],
    "spalc": ["pd.last_cycle_max_error_rad", "spalc.first_cycle_max_error_rad", "spalc.last_cycle_max_error_rad",
              "spalc.cycles"],
    # "±5 % of π/2": the settling band and the target's denominator.
    "smc": ["=5", "=2", "smc.settling_time_5pct_s", "smc-reduced.settling_time_5pct_s", "smc.switching_p2p_V",
            "smc-reduced.switching_p2p_V"],
    "lv-inertia": ["emulated.apparent_load_J_kg_m2", "emulated.apparent_load_f_nm_s_per_rad", "params:load.J",
                   "params:load.f", "emulated.max_speed_error_rad_s", "emulated.peak_load_current_a",
                   "emulated.load_current_limit_a"],
    "lv-backlash": [("emulated.flat_intervals", "ideal.flat_intervals"), "params:duration",
                    "emulated.peak_shaft_torque_nm", "emulated.max_speed_error_rad_s"],
}


def readme_rows() -> dict[str, str]:
    rows = {}
    for line in README.read_text().splitlines():
        m = re.match(r"\| `([\w-]+)` \| .*? \| (.*) \|$", line)
        if m:
            rows[m.group(1)] = m.group(2)
    return rows


def shown(cell: str) -> list[tuple[float, float, str]]:
    """(value, half a unit of its last digit, as written) for each number of ``cell``."""
    out = []
    for m in NUMBER.finditer(cell):
        mantissa, power = m.group(1), m.group(2)
        decimals = len(mantissa.partition(".")[2])
        scale = 10.0 ** int(power.translate(SUPER)) if power else 1.0
        out.append((float(mantissa) * scale, 0.5 * 10.0 ** -decimals * scale, m.group(0)))
    return out


def value_of(result, key: str) -> float:
    if key.startswith("="):
        return float(key[1:])
    if key.startswith("params:"):
        return float(result.params[key.removeprefix("params:")])
    variant, metric = key.split(".", 1)
    return float(result.summary[variant][metric])


@pytest.fixture(scope="module")
def results():
    return {name: experiments.get(name).run() for name in experiments.NAMES}


def test_the_table_has_one_row_per_experiment():
    assert list(readme_rows()) == list(experiments.NAMES)


@pytest.mark.parametrize("name", experiments.NAMES)
def test_each_figure_is_what_the_experiment_prints(name, results):
    numbers = shown(readme_rows()[name])
    spec = SPEC[name]
    assert len(numbers) == len(spec), f"{name}: the README shows {[n[2] for n in numbers]}, the test maps {spec}"
    for (value, half, text), keys in zip(numbers, spec):
        for key in (keys,) if isinstance(keys, str) else keys:
            actual = value_of(results[name], key)
            assert math.isclose(actual, value, abs_tol=half * (1 + 1e-9)), \
                f"{name}: the README says {text} for {key}, the code gives {actual:.6g}"


def test_acfc_estimate_lies_in_the_friction_band_the_readme_names(results):
    r = results["acfc"]
    a = r.params["friction.a"]
    assert 2 * a < r.summary["acfc"]["a_hat_final_V"] < 3 * a
