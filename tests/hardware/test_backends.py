"""One interface, two backends (TCLab's model and hardware): the same checks on a simulated row and on
the emulated board, through sim.batch's interface only."""

from __future__ import annotations

import numpy as np
import pytest

from hardware import connect
from sim.rigs.fractional.batch import COLUMNS, FractionalBatch

from .conftest import TOLERANT, collect, speed_step

C = {name: i for i, name in enumerate(COLUMNS)}


@pytest.fixture(params=["simulator", "emulated board"])
def backend(request, emulator):
    """(a batch of one row, rows(batch, n) → the next n rows as (n, COLUMNS))."""
    config = speed_step(4.0)
    if request.param == "simulator":
        yield FractionalBatch([config], np.random.default_rng(1)), lambda b, n: b.advance(n)[0]
    else:
        with connect(emulator.address, config, **TOLERANT) as rig:
            yield rig, lambda b, n: collect(b, n)[:n]


def test_a_speed_step_settles_and_reset_restarts_the_clock_on_either_backend(backend):
    batch, rows_of = backend
    assert batch.n_sessions == 1 and batch.faulted().tolist() == [False]
    rows = rows_of(batch, 4000)
    assert rows.shape == (4000, len(COLUMNS))
    np.testing.assert_allclose(np.diff(rows[:, C["t"]]), 1e-3, rtol=1e-9)
    # The paper's PID overshoots by about 3 % and settles over seconds: 3.5–4 s in, just above the setpoint.
    assert 4.0 < rows[-500:, C["velocity"]].mean() < 4.2
    assert np.abs(rows[:, C["control"]]).max() <= 10.0
    batch.reset(0)
    again = rows_of(batch, 10)
    assert again[0, C["t"]] == 0.0
    assert batch.take([0]).n_sessions == 1
