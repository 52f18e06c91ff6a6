"""Checkpoint cost of ``analysis/drillstring.py`` (``write_checkpoint``): per checkpoint, CPU and
wall seconds and bytes written, against the whole-log checkpoint it replaced (9f07a93 and before:
every checkpoint pickled the state with the whole log so far; ``_write_whole_log`` below is that
code). Ours writes the state (``checkpoint.pkl``) and one log segment of the rows since the
checkpoint before.

``lumped``   Table 3, 50 s, 1 ms samples, a checkpoint every 5 s (a real run): at each
             checkpoint both writes, timed one after the other in the same callback, each to its
             own folder (the whole log from ``SimulationCheckpoint.join`` of the checkpoints so far,
             outside the timed span).
``fem``      Table 6 at a 50 s run's log size: one real checkpoint of 0.05 s (its 21 logged ports,
             modes, context) tiled to 1 ms samples over 10, 25 and 50 s, 440 events per second (the
             50 s run: 22,009); a checkpoint every 0.5 s, as that run. Ours: the last 0.5 s as one
             segment; the whole-log write of the same log. Also the resume's read of it all.
             Rounds interleaved in one process (the machine is shared).
"""

from __future__ import annotations

import dataclasses
import os
import pickle
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from downhole_dynamics.analysis import drillstring  # noqa: E402
from downhole_dynamics.diagrams.drillstring import load_drillstring_scenario, run_drillstring  # noqa: E402
from downhole_dynamics.diagrams.simulate import ModeEvent, SimulationCheckpoint  # noqa: E402

FEM_EVENTS_PER_S = 22009 / 50.0     # docs/runs/table6_50s
FEM_INTERVAL = 0.5                  # s between checkpoints in that run


def _write_whole_log(path: Path, checkpoint) -> None:
    """The checkpoint as written up to 9f07a93: the state and the whole log, stacked per port."""
    samples = {name: np.vstack(rows) if rows else None for name, rows in checkpoint.samples.items()}
    packed = dict(vars(checkpoint), samples=samples)
    temporary = path.with_name(path.name + ".tmp")
    with open(temporary, "wb") as handle:
        handle.write(pickle.dumps(packed, protocol=pickle.HIGHEST_PROTOCOL))
        handle.flush()
        os.fsync(handle.fileno())
    os.replace(temporary, path)


def _timed(write) -> tuple[float, float]:
    wall, cpu = time.perf_counter(), time.process_time()
    write()
    return time.process_time() - cpu, time.perf_counter() - wall


def _written(folder: Path, segment: int) -> int:
    """Bytes of checkpoint ``segment``: its log segment and the checkpoint.pkl that counts it."""
    return ((folder / drillstring.CHECKPOINT_FILE).stat().st_size
            + (folder / drillstring.CHECKPOINT_LOG_DIR / f"segment_{segment:05d}.pkl").stat().st_size)


def _lumped(work: Path) -> dict:
    ours, whole = work / "ours", work / "whole"
    ours.mkdir()
    whole.mkdir()
    saved, rows = [], []

    def both(checkpoint):
        saved.append(checkpoint)
        joined = SimulationCheckpoint.join(saved)
        cpu, wall = _timed(lambda: drillstring.write_checkpoint(ours, checkpoint, len(saved) - 1))
        written = _written(ours, len(saved) - 1)
        whole_cpu, whole_wall = _timed(lambda: _write_whole_log(whole / "checkpoint.pkl", joined))
        rows.append({"t_s": checkpoint.t, "samples": len(joined.times), "cpu_s": cpu, "wall_s": wall,
                     "bytes": written, "whole_log_cpu_s": whole_cpu, "whole_log_wall_s": whole_wall,
                     "whole_log_bytes": (whole / "checkpoint.pkl").stat().st_size})

    res = run_drillstring(load_drillstring_scenario("thesis_table3"), t_final=50.0, progress=False, log_period=1e-3,
                          checkpoint_every=5.0, on_checkpoint=both)
    assert res.status == "completed", res.message
    return {"checkpoints": rows,
            "sum": {key: sum(r[key] for r in rows) for key in ("cpu_s", "wall_s", "bytes", "whole_log_cpu_s",
                                                                "whole_log_wall_s", "whole_log_bytes")}}


def _fem(work: Path, rounds: int = 3) -> dict:
    saved = []
    run_drillstring(load_drillstring_scenario("thesis_table6"), t_final=0.06, progress=False, log_period=1e-3,
                    checkpoint_every=0.05, on_checkpoint=saved.append, stop_requested=lambda: bool(saved))
    real = saved[0]
    n_real = len(real.times)
    event = ModeEvent(0.1, "stabilizer_node6", "rolling", "sliding_negative")

    def log_of(seconds: float, first_sample: int = 0, first_event: int = 0) -> SimulationCheckpoint:
        n = int(round(1000 * seconds))
        reps = -(-n // n_real)
        return dataclasses.replace(
            real, times=list(np.arange(first_sample, first_sample + n) * 1e-3),
            samples={name: [r.copy() for r in (list(rows) * reps)[:n]] for name, rows in real.samples.items()},
            mode_samples={label: (list(modes) * reps)[:n] for label, modes in real.mode_samples.items()},
            events=[dataclasses.replace(event, t=(first_event + i) / FEM_EVENTS_PER_S)
                    for i in range(int(round(seconds * FEM_EVENTS_PER_S)))],
            first_sample=first_sample, first_event=first_event)

    rows_per, events_per = int(round(1000 * FEM_INTERVAL)), int(round(FEM_INTERVAL * FEM_EVENTS_PER_S))
    out = []
    for round_ in range(rounds):
        for seconds in (10.0, 25.0, 50.0):
            folder = work / f"fem_{round_}_{seconds:g}"
            folder.mkdir()
            whole = log_of(seconds)
            whole_cpu, whole_wall = _timed(lambda: _write_whole_log(folder / "whole.pkl", whole))
            whole_bytes = (folder / "whole.pkl").stat().st_size
            (folder / "whole.pkl").unlink()
            del whole
            last = int(round(seconds / FEM_INTERVAL)) - 1
            for i in range(last):        # the segments of the checkpoints before, untimed
                drillstring.write_checkpoint(folder, log_of(FEM_INTERVAL, rows_per * i, events_per * i), i)
            checkpoint = log_of(FEM_INTERVAL, rows_per * last, events_per * last)
            cpu, wall = _timed(lambda: drillstring.write_checkpoint(folder, checkpoint, last))
            written = _written(folder, last)
            read_cpu = time.process_time()
            resumed, _ = drillstring.read_checkpoint(folder)
            read_cpu = time.process_time() - read_cpu
            assert len(resumed.times) == rows_per * (last + 1)
            del resumed
            shutil.rmtree(folder)
            out.append({"round": round_, "log_s": seconds, "cpu_s": cpu, "wall_s": wall, "bytes": written,
                        "resume_read_cpu_s": read_cpu, "whole_log_cpu_s": whole_cpu,
                        "whole_log_wall_s": whole_wall, "whole_log_bytes": whole_bytes})
    return {"samples_per_s": 1000, "row_bytes": sum(rows[0].nbytes for rows in real.samples.values()),
            "checkpoint_every_s": FEM_INTERVAL, "per_checkpoint": out}


def run() -> dict:
    with tempfile.TemporaryDirectory(prefix="bench_checkpoint_") as work:
        work = Path(work)
        (work / "lumped").mkdir()
        return {"lumped_table3_50s_every_5s": _lumped(work / "lumped"), "fem_table6_log_scaled": _fem(work)}


if __name__ == "__main__":
    import json
    print(json.dumps(run(), indent=2, default=float))
