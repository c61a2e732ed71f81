"""Overfitting the visible run does not pay: an answer tuned to pass the scenario the student can see
fails a hidden one — another noise seed — and loses exactly those points."""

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
    # ada's own design (spec: 13 % overshoot, 0.26 s rise) with Ki raised until the visible run's overshoot
    # reads 13.77 %, inside the ±1 point; the tachometer's 0.49-point codes read 14.26 % on the third seed.
    ("speed_step", _pid(kp=3.531494, ki=10.1096, kd=0.0), "overshoot",
     "the 2 rad/s step on a third noise seed — hidden"),
    # ada's derivative_filter design (Kd 0.13 set by her spec) with the filter opened until the visible run's
    # sample-to-sample change sits just under her 0.26 V budget; another noise seed puts it just over.
    ("derivative_filter", _pid(kp=2.307421, ki=4.105851, derivative_filter_rad_s=126.8), "control noise",
     "the 2 rad/s step on another noise seed — hidden"),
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
