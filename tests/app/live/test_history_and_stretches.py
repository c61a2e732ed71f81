"""The two stores of a session's samples: the bounded memory its plots and streams read, and the file that
holds only the stretches Record was on, each row with its own sample index."""

from __future__ import annotations

import numpy as np

from app.live.history import History
from app.live.recording import STRETCHES, Recording, Stretch


def _rows(start: int, n: int, width: int = 3) -> np.ndarray:
    """Rows whose first value is their sample index, so a row read back says where it came from."""
    rows = np.zeros((n, width))
    rows[:, 0] = np.arange(start, start + n)
    return rows


def test_the_history_keeps_the_newest_samples_up_to_its_bound():
    history = History(3, max_samples=100)
    for start in range(0, 1000, 25):  # 40 ticks of 25 samples (25 ms at 1 kHz)
        history.append(start, _rows(start, 25))
    assert history.end == 1000 and 900 <= history.start <= 925  # whole chunks: at most one more than asked
    assert list(history.read(950, 980)[:, 0]) == list(range(950, 980))  # across two chunks
    assert history.read(0, 960)[0, 0] == history.start  # older than it holds: from its oldest
    assert len(history.read(1000, 2000)) == 0


def test_a_history_after_a_gap_holds_only_what_came_after():
    history = History(3, max_samples=100)
    history.append(0, _rows(0, 50))
    history.append(500, _rows(500, 10))  # a restart: the samples between were never made here
    assert (history.start, history.end) == (500, 510)


def test_a_recording_holds_the_stretches_record_was_on_and_reads_them_back_after_a_restart(tmp_path):
    rec = Recording.create(tmp_path / "r", ("t", "a", "b"), {})
    rec.append(_rows(0, 100), 0)
    rec.append(_rows(100, 50), 100)  # contiguous: the same stretch
    rec.append(_rows(400, 30), 400)  # Record was off for 250 samples
    assert rec.stretches == [Stretch(0, 0, 150), Stretch(400, 150, 30)]
    assert (rec.count, rec.end_index, rec.nbytes) == (180, 430, 180 * 24)
    assert rec.covers(10, 150) and rec.covers(400, 430) and not rec.covers(140, 410)
    assert list(rec.read(140, 410)[:, 0]) == [*range(140, 150), *range(400, 410)]
    rec.close()
    with open(tmp_path / "r" / STRETCHES, "ab") as fh:  # a stretch line torn by a crash
        fh.write(b'{"index": 9')
    again = Recording(tmp_path / "r", ("t", "a", "b"))
    assert again.stretches == rec.stretches and again.end_index == 430
    again.close()


def test_rows_appended_without_an_index_are_one_stretch_from_zero(tmp_path):
    rec = Recording.create(tmp_path / "r", ("t",), {})
    rec.append(_rows(0, 10, width=1))
    rec.append(_rows(10, 5, width=1))
    assert rec.stretches == [Stretch(0, 0, 15)]
    rec.append(_rows(100, 5, width=1), 100)  # then one with an index: the first stretch is written down too
    rec.close()
    assert Recording(tmp_path / "r", ("t",)).stretches == [Stretch(0, 0, 15), Stretch(100, 15, 5)]
