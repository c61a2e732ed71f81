"""The one batch interface a live session drives (sim.batch): take rows out, join
batches, and every row goes on exactly as it would have, on both rigs."""

from __future__ import annotations

import numpy as np
import pytest

from sim.rigs import RIGS

SETUPS = {
    "fractional": [{}, {"controller": {"kind": "afc"}, "load": {"profile": {"kind": "sine", "amplitude": 2.0}}},
                   {"controller": {"kind": "rc", "rc": {"period_s": 0.5}}, "reference": {"kind": "square"}},
                   {"rig": {"velocity_source": "encoder"}, "controller": {"kind": "smc"}}],
    "dynamic": [{}, {"load": {"kind": "backlash"}}, {"load": {"kind": "stiction"}}, {"load": {"kind": "none"}}],
}


def batch_of(rig: str, seed: int = 3):
    kind = RIGS[rig]
    configs = [kind.config(kind.validate(s)) for s in SETUPS[rig]]
    return kind.batch(configs, np.random.default_rng(seed))


@pytest.mark.parametrize("rig", list(RIGS))
def test_rows_taken_out_and_joined_back_go_on_as_if_never_moved(rig):
    steady = batch_of(rig)
    moved = batch_of(rig)
    first = steady.advance(300)
    assert np.array_equal(first, moved.advance(300))
    # Split the batch, run one part alone a while, join them back in another order.
    evens, odds = moved.take([0, 2]), moved.take([1, 3])
    assert (evens.n_sessions, odds.n_sessions) == (2, 2)
    assert evens.configs == [moved.configs[0], moved.configs[2]]
    rejoined = odds.joined([evens])
    later = steady.advance(400)
    again = rejoined.advance(400)
    assert np.array_equal(again[[2, 0, 3, 1]], later)


@pytest.mark.parametrize("rig", list(RIGS))
def test_a_taken_row_is_a_copy_the_source_batch_is_untouched(rig):
    batch = batch_of(rig)
    batch.advance(100)
    row = batch.take([1])
    row.advance(500)
    alone = batch_of(rig)
    alone.advance(100)
    assert np.array_equal(batch.advance(10), alone.advance(10))


def test_joining_pads_repetitive_memory_so_short_and_long_rows_share_a_batch():
    kind = RIGS["fractional"]
    short = kind.batch([kind.config(kind.validate({}))], np.random.default_rng(1))
    long_setup = kind.validate({"controller": {"kind": "rc", "rc": {"period_s": 2.0}}})
    long = kind.batch([kind.config(long_setup)], np.random.default_rng(2))
    both = short.joined([long])
    out = both.advance(3000)
    assert np.array_equal(out[1], kind.batch([kind.config(long_setup)], np.random.default_rng(2)).advance(3000)[0])
    assert kind.memory_samples(both.configs[1]) == 2000 and kind.memory_samples(both.configs[0]) == 0


@pytest.mark.parametrize("rig", list(RIGS))
def test_faulted_and_reset_are_per_row(rig):
    batch = batch_of(rig)
    batch.advance(50)
    batch.reset(2)
    out = batch.advance(1)
    assert out[2, 0, 0] == 0.0 and out[0, 0, 0] > 0.0  # row 2's time restarted, row 0's went on
    assert batch.faulted().shape == (4,) and not batch.faulted().any()
