"""Figures of experiment runs, drawn like the papers' (matplotlib, no screen).

Each panel draws what the variant should have done beside what it did: the
reference (a wide grey line behind the traces), zero on an error panel, the
value an estimate should reach. Variants differ in colour *and* dash and
marker, so two that coincide (the LV rig's emulated and ideal loads) both
stay visible. A trace that chatters (sliding-mode control) is drawn as its
min–max envelope with the mean through it, not as a solid band. An AFC run
gets a panel of the error's amplitude at the load's frequency on a log
scale, where its fall by four decades can be seen.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from sim.experiments import Experiment, ExperimentResult  # noqa: E402
from sim.metrics import lockin_amplitude  # noqa: E402

COLOURS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd")
DASHES = ("-", (0, (5, 2)), (0, (1, 1.2)), "-.")
MARKERS = ("", "o", "s", "^")
REFERENCE = {"color": "0.55", "lw": 3.0, "alpha": 0.55, "zorder": 1, "solid_capstyle": "butt"}
TARGET = {"color": "black", "lw": 0.8, "ls": (0, (2, 2)), "zorder": 1}
ENVELOPE_BINS = 500

#: What an adaptive estimate is, for the legend (per experiment and column).
EXPLAIN = {
    ("afc", "theta1"): "θ₁: AFC's cos ω₁t coefficient of the load",
    ("afc", "theta2"): "θ₂: AFC's sin ω₁t coefficient of the load",
    ("acfc", "a_hat"): "â: ACFC's estimate of the friction level",
    ("spalc", "a_hat"): "â: SPALC's learned load a(x)",
}
ERRORS = {"error": "0 (no error)", "velocity_error": "0 (as the ideal load)",
          "position_error": "0 (as the ideal load)"}


def _style(k: int, n: int) -> dict:
    # Markers start at different samples so coinciding traces show both.
    return {"color": COLOURS[k % len(COLOURS)], "ls": DASHES[k % len(DASHES)], "lw": 1.0 + 0.25 * k,
            "marker": MARKERS[k % len(MARKERS)], "markersize": 3.5, "markerfacecolor": "none",
            "markevery": (int(n * (0.02 + 0.03 * k)), max(1, n // 14))}


def chatters(x: np.ndarray) -> bool:
    """Switches faster than a panel can draw: several reversals per envelope bin, over much of the range."""
    if len(x) < 4 * ENVELOPE_BINS:
        return False
    d = np.diff(x)
    steps = np.sign(d[d != 0])  # a bang-bang signal is flat between switches: count only its moves
    reversals = int(np.count_nonzero(steps[1:] != steps[:-1]))
    # Width of the fast part only: a slow sine's slope across a bin is not chatter.
    n = max(3, len(x) // ENVELOPE_BINS)
    fast = x - np.convolve(x, np.ones(n) / n, mode="same")
    bins = np.array_split(fast[n:-n], ENVELOPE_BINS)
    width = np.percentile([b.max() - b.min() for b in bins], 75)
    span = float(np.ptp(x)) or 1.0
    return bool(reversals > 2 * ENVELOPE_BINS and width > 0.1 * span)


def _envelope(t: np.ndarray, x: np.ndarray):
    tb = [b.mean() for b in np.array_split(t, ENVELOPE_BINS)]
    xb = np.array_split(x, ENVELOPE_BINS)
    return np.array(tb), np.array([b.min() for b in xb]), np.array([b.max() for b in xb]), \
        np.array([b.mean() for b in xb])


def _trace(ax, t, x, label, k, n):
    style = _style(k, n)
    if chatters(x):
        tb, lo, hi, mean = _envelope(t, x)
        ax.fill_between(tb, lo, hi, color=style["color"], alpha=0.22, lw=0)
        dt_ms = 1e3 * (t[-1] - t[0]) / ENVELOPE_BINS
        ax.plot(tb, mean, label=f"{label} (mean; band: min–max per {dt_ms:.0f} ms)",
                **{**style, "markevery": (k, max(1, ENVELOPE_BINS // 14))})
    else:
        ax.plot(t, x, label=label, **style)


def _reference_of(exp: Experiment, result: ExperimentResult, column: str):
    """(time, values, label) of what ``column`` should follow, if the run has one."""
    first = next(iter(result.traces.values()))
    if "reference" in first and column in ("velocity", "position") \
            and first.units.get("reference") == first.units.get(column):
        return first["t"], first["reference"], "reference r(t)"
    if column == "velocity" and "trajectory_velocity" in first:
        return first["t"], first["trajectory_velocity"], "trajectory (the speed the load should have)"
    if column == "shaft_torque" and "drive_torque" in first:
        return first["t"], first["drive_torque"], "drive torque (the input)"
    if exp.name == "spalc" and column == "a_hat" and "position" in first:
        p = result.params
        a = float(p["load.offset"]) + float(p["load.amplitude"]) * np.sin(float(p["load.frequency"])
                                                                           * first["position"])
        return first["t"], a, "true a(x) at the position"
    return None


def _targets(exp: Experiment, result: ExperimentResult, column: str) -> list[tuple[float, str]]:
    """Constant values a panel should be read against."""
    s = result.summary
    if column in ERRORS:
        return [(0.0, ERRORS[column])]
    if exp.name == "afc" and column in ("theta1", "theta2") and "afc" in s:
        return [(s["afc"].get("expected_theta1_V", 0.0), "load's cos coefficient (θ₁'s target)"),
                (s["afc"].get("expected_theta2_V", 0.0), "load's sin coefficient (θ₂'s target)")]
    return []


def _draw_panel(ax, exp: Experiment, result: ExperimentResult, column: str, label: str) -> None:
    ref = _reference_of(exp, result, column)
    if ref is not None:
        ax.plot(ref[0], ref[1], label=ref[2], **REFERENCE)
    for value, text in _targets(exp, result, column):
        ax.axhline(value, label=text if column in ERRORS else f"{text}: {value:g}", **TARGET)
    if exp.name == "acfc" and column == "a_hat":
        a = float(result.params["friction.a"])
        ax.axhspan(2 * a, 3 * a, color="0.85", zorder=0, label=f"2a–3a = {2 * a:g}–{3 * a:g} V (friction near rest)")
    # The AFC panel shows both estimates, each with its meaning.
    columns = ("theta1", "theta2") if exp.name == "afc" and column == "theta2" else (column,)
    for v, (variant, trace) in enumerate(result.traces.items()):
        for c, col in enumerate(columns):
            # One colour per variant in every panel; the columns of a two-column panel (AFC's θ₁, θ₂, drawn
            # for the one variant that has them) take the styles after the variants'.
            k = v if len(columns) == 1 else len(result.traces) + c
            if col not in trace:
                continue
            x = np.asarray(trace[col], float)
            if (exp.name, col) in EXPLAIN and not np.any(x):
                continue  # a variant without the estimate (baseline: none) is not a zero estimate
            name = f"{variant}: {EXPLAIN[(exp.name, col)]}" if (exp.name, col) in EXPLAIN else variant
            _trace(ax, trace["t"], x, name, k, len(x))
    ax.set_ylabel(label if len(columns) == 1 else "θ [V]")


def _draw_amplitude(ax, result: ExperimentResult) -> None:
    """The error's amplitude at ω₁ on a log scale: a lock-in over 3 load periods, every period."""
    omega = float(result.params["disturbance.omega"])
    period = 2 * math.pi / omega
    for k, (variant, trace) in enumerate(result.traces.items()):
        t, e = trace["t"], trace["error"]
        starts = np.arange(t[0], t[-1] - 3 * period + 1e-12, period)
        amps = [lockin_amplitude(t[m], e[m], omega) for m in ((t >= a) & (t < a + 3 * period) for a in starts)]
        final = result.summary.get(variant, {}).get("error_amplitude_rad_s")
        said = f" (summary: {final:.2g} rad/s)" if final is not None else ""
        style = {**_style(k, len(amps)), "markevery": 1, "markersize": 2.5}
        ax.semilogy(starts + 1.5 * period, np.maximum(amps, 1e-12), label=f"{variant}{said}", **style)
    ax.set_ylabel("error amplitude\nat ω₁ [rad/s]")


def draw_experiment(exp: Experiment, result: ExperimentResult) -> plt.Figure:
    """The figure of a run: sim's panels for ``exp``, plus the error amplitude where a load has a frequency."""
    rows = list(exp.figure or (("error", "error"),))
    first = next(iter(result.traces.values()))
    amplitude = "disturbance.omega" in result.params and "error" in first
    panels = rows + ([("__amplitude__", "")] if amplitude else [])
    fig, axes = plt.subplots(len(panels), 1, figsize=(9, 2.3 * len(panels)), sharex=True, squeeze=False)
    for ax, (column, label) in zip(axes[:, 0], panels):
        if column == "__amplitude__":
            _draw_amplitude(ax, result)
        else:
            _draw_panel(ax, exp, result, column, label)
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=7, ncol=2 if len(ax.get_legend_handles_labels()[0]) > 2 else 1,
                  framealpha=0.85)
    axes[-1, 0].set_xlabel("time [s]")
    fig.suptitle(f"{exp.title} ({exp.name})")
    fig.tight_layout()
    return fig


def plot_experiment(exp: Experiment, result: ExperimentResult, path: Path) -> None:
    fig = draw_experiment(exp, result)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
