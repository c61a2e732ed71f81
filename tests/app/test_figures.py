"""The experiment figures a student reads (app/figures.py): each panel shows what
the run should have done, variants that coincide stay apart, chatter is an
envelope, AFC's fall is on a log axis, the estimates say what they are; and
the summary tables fit 100 columns."""

from __future__ import annotations

import matplotlib.pyplot as plt
import pytest
from matplotlib.collections import PolyCollection

from app.cli import _format_table
from app.figures import chatters, draw_experiment
from sim import experiments

# Short runs: the structure does not depend on the length (AFC gets its 60 s to fall, SPALC two cycles).
SHORT = {"afc": 60, "rc": 40, "acfc": 20, "spalc": 40, "smc": 10, "lv-inertia": 2, "lv-backlash": 2}
REFERENCE_WORDS = ("reference", "trajectory", "drive torque", "true a(x)")


@pytest.fixture(scope="module")
def figures():
    out = {}
    for name in experiments.NAMES:
        exp = experiments.get(name)
        result = exp.run({"duration": SHORT[name]})
        out[name] = (result, draw_experiment(exp, result))
    yield out
    plt.close("all")


def labels(ax) -> list[str]:
    return ax.get_legend_handles_labels()[1]


@pytest.mark.parametrize("name", experiments.NAMES)
def test_every_figure_draws_the_reference_and_zero_under_each_error(name, figures):
    _, fig = figures[name]
    every = [lab for ax in fig.axes for lab in labels(ax)]
    assert any(word in lab for lab in every for word in REFERENCE_WORDS), every
    for ax in fig.axes:
        if "error" in ax.get_ylabel() and ax.get_yscale() == "linear":
            assert any(lab.startswith("0 (") for lab in labels(ax)), (name, ax.get_ylabel(), labels(ax))


@pytest.mark.parametrize("name", experiments.NAMES)
def test_variants_differ_in_more_than_colour(name, figures):
    result, fig = figures[name]
    for ax in fig.axes:
        styles = {}
        for line in ax.get_lines():
            if line.get_label() in result.traces:
                styles[line.get_label()] = (str(line.get_linestyle()), line.get_marker())
        # Colour-blind readers and coinciding traces: dash or marker tells variants apart too.
        assert len(set(styles.values())) == len(styles), (name, ax.get_ylabel(), styles)


def test_chattering_control_is_an_envelope_not_a_band(figures):
    result, fig = figures["smc"]
    assert chatters(result.traces["smc"]["control"])
    control = next(ax for ax in fig.axes if ax.get_ylabel().startswith("control"))
    assert any(isinstance(c, PolyCollection) for c in control.collections)
    assert any("band: min–max" in lab for lab in labels(control))
    # A smooth trace is drawn as itself.
    assert not chatters(result.traces["smc"]["position"])


def test_afc_error_amplitude_on_a_log_axis_falls_by_decades(figures):
    result, fig = figures["afc"]
    log = [ax for ax in fig.axes if ax.get_yscale() == "log"]
    assert len(log) == 1
    afc = next(line for line in log[0].get_lines() if line.get_label().startswith("afc"))
    y = afc.get_ydata()
    assert y.max() / y[-1] > 100, (y.max(), y[-1])


@pytest.mark.parametrize("name, words", [("afc", ("θ₁: AFC's cos", "θ₂: AFC's sin", "θ₂'s target")),
                                         ("acfc", ("â: ACFC's estimate", "2a–3a")),
                                         ("spalc", ("â: SPALC's learned", "true a(x)"))])
def test_estimates_are_explained_in_the_legend(name, words, figures):
    _, fig = figures[name]
    every = " | ".join(lab for ax in fig.axes for lab in labels(ax))
    for word in words:
        assert word in every, (word, every)


@pytest.mark.parametrize("name", experiments.NAMES)
def test_summary_tables_fit_100_columns(name, figures):
    result, _ = figures[name]
    table = _format_table(result.summary)
    assert max(len(line) for line in table.splitlines()) <= 100, table
    for variant in result.summary:
        assert variant in table
