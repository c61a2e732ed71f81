"""What a recorded second costs on disk, per rig and sample period, and what a
compact format would save (issue 9, item 8); and whether a 3-hour lab fits a
student's quota (issue 19, item 3).

Each case records the columns a new session records by default
(:func:`app.live.session.recorded_columns`: the rig's signals and the
internals of the law it opened with, PID here) beside what recording every
column took before (``all_columns_bytes_per_s``); ``three_hour_lab`` is a lab
recording for its whole 3 hours at 1 kHz — the most a lab session records,
since it records from its start — against the default 2 GiB quota.

Each rig runs its default setup (at the rates the server allows) through the
batched engine for ``--seconds`` of rig time, written with the server's own
``Recording`` one scheduler tick (25 ms) at a time, so the figure is the
file's size, not arithmetic. Then the same rows in the candidates:

- ``float32_but_t``: ``t`` stays float64, every other column float32;
  reports the columns it changes and each one's largest error relative to
  the column's range (lossy: the stream and CSV would no longer carry the
  values the rig computed);
- ``zstd1`` / ``zstd3``: each tick's chunk compressed (lossless), with the
  CPU it costs per recorded second;
- ``zstd1_shuffled``: the chunk byte-shuffled (bytes of equal weight
  together) first, which is what makes floats compress.

Prints one JSON document. Run: ``.venv/bin/python benchmarks/recording_size.py [--seconds 20]``.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import zstandard

# The repository first: this folder's sandbox.py (a benchmark) must not stand in for the sandbox package.
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from app.live.recording import Recording  # noqa: E402
from app.live.session import recorded_columns  # noqa: E402
from app.settings import Settings  # noqa: E402
from sim.rigs import RIGS, RigKind  # noqa: E402

TICK_S = 0.025


def _rows(engine: RigKind, dt: float | None, seconds: float) -> tuple[np.ndarray, float, tuple[str, ...]]:
    setup = engine.validate({} if dt is None else {"rig": {"sample_period_s": dt}})
    dt = engine.sample_period_s(setup)
    batch = engine.batch([engine.config(setup)], np.random.default_rng(1))
    per_tick = round(TICK_S / dt)
    chunks = [batch.advance(per_tick)[0] for _ in range(round(seconds / TICK_S))]
    return np.concatenate(chunks), dt, recorded_columns(engine, setup)


def _file_bytes(columns: tuple[str, ...], rows: np.ndarray, per_tick: int) -> int:
    """The size of the server's own recording of ``rows`` (one append a tick, as the scheduler writes)."""
    with tempfile.TemporaryDirectory() as tmp:
        rec = Recording.create(Path(tmp) / "r", columns, {})
        for start in range(0, len(rows), per_tick):
            rec.append(rows[start:start + per_tick], start)
        size = rec.path.stat().st_size
        rec.close()
    return size


def measure(rig: str, engine: RigKind, dt: float | None, seconds: float) -> dict:
    all_rows, dt, columns = _rows(engine, dt, seconds)
    rows = np.ascontiguousarray(all_rows[:, [engine.columns.index(c) for c in columns]])
    per_tick = round(TICK_S / dt)
    rig_s = len(rows) * dt
    file_bytes = _file_bytes(columns, rows, per_tick)
    before = _file_bytes(engine.columns, all_rows, per_tick)  # every column, as every session recorded until now
    out = {"rig": rig, "sample_period_s": dt, "columns": len(columns), "all_columns": len(engine.columns),
           "rig_s": rig_s, "float64_bytes_per_s": file_bytes / rig_s,
           "bytes_per_recorded_minute": file_bytes / rig_s * 60, "all_columns_bytes_per_s": before / rig_s,
           "one_hour_cap_gb": file_bytes / rig_s * 3600 / 1e9}

    f32_bytes = len(rows) * (8 + 4 * (rows.shape[1] - 1))
    changed = {}
    for j, name in enumerate(columns[1:], start=1):
        col = rows[:, j]
        err = float(np.max(np.abs(col.astype(np.float32).astype(np.float64) - col)))
        if err:
            changed[name] = float(f"{err / max(float(np.ptp(col)), 1e-300):.2g}")
    out["float32_but_t"] = {"bytes_per_s": f32_bytes / rig_s, "ratio": f32_bytes / file_bytes,
                            "lossy_columns": len(changed), "worst_relative_error": changed}

    chunks = [rows[s:s + per_tick] for s in range(0, len(rows), per_tick)]
    for label, level, shuffle in (("zstd1", 1, False), ("zstd3", 3, False), ("zstd1_shuffled", 1, True)):
        cctx = zstandard.ZstdCompressor(level=level)
        t0 = time.process_time()
        size = 0
        for chunk in chunks:
            raw = np.ascontiguousarray(chunk)
            if shuffle:
                raw = raw.view(np.uint8).reshape(-1, 8).T.copy()
            size += len(cctx.compress(raw.tobytes()))
        cpu = time.process_time() - t0
        out[label] = {"bytes_per_s": round(size / rig_s), "ratio": round(size / file_bytes, 3),
                      "cpu_ms_per_recorded_s": round(1e3 * cpu / rig_s, 2)}
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=20.0)
    args = parser.parse_args()
    engines = RIGS
    cases = [("fractional", 1e-3), ("fractional", 1e-4), ("dynamic", None)]
    results = [measure(rig, engines[rig], dt, args.seconds) for rig, dt in cases if rig in engines]
    print(json.dumps({"benchmark": "recording_size", "seconds": args.seconds, "results": results,
                      "three_hour_lab": three_hour_lab(results[0])}, indent=2))


def three_hour_lab(one_khz: dict, hours: float = 3.0) -> dict:
    """A lab session recording all ``hours`` at 1 kHz (the fractional rig's default columns) vs the quota."""
    quota = Settings().storage_quota_per_student_bytes
    per_s = one_khz["float64_bytes_per_s"]
    lab = per_s * hours * 3600
    before = one_khz["all_columns_bytes_per_s"] * hours * 3600
    return {"hours": hours, "sample_period_s": one_khz["sample_period_s"], "columns": one_khz["columns"],
            "bytes_per_recorded_minute": per_s * 60, "bytes": lab, "quota_bytes": quota,
            "share_of_quota": round(lab / quota, 3), "fits": lab < quota,
            "room_bytes": quota - lab, "hours_the_quota_holds": round(quota / per_s / 3600, 2),
            "all_columns_bytes": before, "all_columns_share_of_quota": round(before / quota, 3)}


if __name__ == "__main__":
    main()
