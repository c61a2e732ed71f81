"""A minute of rig time at 1 kHz through the whole stack, with no frame lost, repeated or reordered.

Free-running emulator (each period ends when its command arrives, so the
minute takes a few seconds of wall time); the frames, the pty, pyserial, the
real-time process and the shared-memory hand-over are the real ones.
"""

from __future__ import annotations

import numpy as np

from hardware import connect
from sim.rigs.fractional.batch import COLUMNS

from .conftest import TOLERANT, collect, speed_step

N_SAMPLES = 60_000  # 60 s at 1 ms


def test_sixty_seconds_of_1khz_frames_arrive_complete_and_in_order(emulator):
    with connect(emulator.address, speed_step(5.0), **TOLERANT) as rig:
        rows = collect(rig, N_SAMPLES, timeout_s=120.0)[:N_SAMPLES]
        status = rig.status()
    assert status.fault is None
    assert len(rows) == N_SAMPLES
    t = rows[:, COLUMNS.index("t")]
    # Sample k at k ms exactly: a lost frame would leave a 2 ms step, a repeated or reordered one a step ≤ 0.
    np.testing.assert_array_equal(np.round(t * 1e3).astype(np.int64), np.arange(N_SAMPLES))
    assert status.timing.lost_frames == 0 and status.reordered_frames == 0
    # Free-running, a period whose command takes over 10 ms (this shared host stalling) ends without it:
    # counted, never silent. On an idle host it is 0.
    assert status.timing.missed_deadlines < N_SAMPLES // 200
    assert status.crc_errors == 0 and status.bad_frames == 0 and status.ring_overruns == 0
    # The loop was closed all along: the speed settled at the setpoint.
    assert abs(rows[-5000:, COLUMNS.index("velocity")].mean() - 5.0) < 0.02
