"""Overfitting the visible run does not pay: an answer tuned to pass the scenario the student can see
fails a hidden one — another load step, another noise seed — and loses exactly those points."""

from __future__ import annotations

import pytest

from .conftest import grade


def _pid(**gains):
    return {"setup": {"controller": {"pid": gains}}}


def _visible_and_hidden(g):
    visible = [c for c in g.checks if "hidden" not in c.scenario]
    hidden = [c for c in g.checks if "hidden" in c.scenario]
    return visible, hidden


@pytest.mark.parametrize(("task", "answer", "check", "scenario"), [
    # A weak integrator: back within 0.1 rad/s in 0.5 s after the 1.5 V step, not after the 2.5 V one.
    ("load_step", _pid(kp=4.0, ki=20.0, kd=0.0), "recovery", "a 2.5 V brake step — hidden"),
    # The derivative's filter opened until the visible run's sample-to-sample change sits just under 0.3 V rms;
    # another noise seed puts it just over.
    ("derivative_filter", _pid(kp=8.0, ki=40.0, kd=0.05, derivative_filter_rad_s=290.0), "control noise",
     "another noise seed — hidden"),
])
def test_tuned_to_the_visible_run_it_fails_a_hidden_one_and_loses_those_points(task, answer, check, scenario):
    g = grade("pid_tuning", task, "ada", answer)
    visible, hidden = _visible_and_hidden(g)
    assert visible and all(c.passed for c in visible), [c.feedback for c in visible if not c.passed]
    lost = [c for c in hidden if not c.passed]
    assert [(c.name, c.scenario) for c in lost] == [(check, scenario)]
    assert scenario in lost[0].feedback and "asked" in lost[0].feedback
    # The points lost are the hidden scenario's share of that check, no more, no less.
    assert g.points == pytest.approx(g.max_points - lost[0].max_points)
    assert g.score == pytest.approx(1.0 - lost[0].max_points / g.max_points) and g.score < 1.0
    # Its plot is there too, marked hidden: the student sees the run that cost the points.
    assert any(p.hidden and p.scenario + " — hidden" == scenario for p in g.plots)
