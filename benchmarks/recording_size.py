"""What a recorded second costs on disk, per rig and sample period, and what a
compact format would save (issue 9, item 8).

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
import tempfile
import time
from pathlib import Path

import numpy as np
import zstandard

from app.live.recording import Recording
from sim.rigs import RIGS, RigKind

TICK_S = 0.025


def _rows(engine: RigKind, dt: float | None, seconds: float) -> tuple[np.ndarray, float]:
    setup = engine.validate({} if dt is None else {"rig": {"sample_period_s": dt}})
    dt = engine.sample_period_s(setup)
    batch = engine.batch([engine.config(setup)], np.random.default_rng(1))
    per_tick = round(TICK_S / dt)
    chunks = [batch.advance(per_tick)[0] for _ in range(round(seconds / TICK_S))]
    return np.concatenate(chunks), dt


def measure(rig: str, engine: RigKind, dt: float | None, seconds: float) -> dict:
    rows, dt = _rows(engine, dt, seconds)
    per_tick = round(TICK_S / dt)
    rig_s = len(rows) * dt
    with tempfile.TemporaryDirectory() as tmp:
        rec = Recording.create(Path(tmp) / "r", engine.columns, {})
        for start in range(0, len(rows), per_tick):
            rec.append(rows[start:start + per_tick])
        file_bytes = rec.path.stat().st_size
        rec.close()
    out = {"rig": rig, "sample_period_s": dt, "columns": len(engine.columns), "rig_s": rig_s,
           "float64_bytes_per_s": file_bytes / rig_s, "one_hour_cap_gb": file_bytes / rig_s * 3600 / 1e9}

    f32_bytes = len(rows) * (8 + 4 * (rows.shape[1] - 1))
    changed = {}
    for j, name in enumerate(engine.columns[1:], start=1):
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
    print(json.dumps({"benchmark": "recording_size", "seconds": args.seconds, "results": results}, indent=2))


if __name__ == "__main__":
    main()
