"""One sweep runner for every parameter study: cells of scenario changes -> a results table.

::

    from downhole_dynamics.analysis.sweep import grid, run_sweep
    cells = grid(rpm=[40, 80, 120], wob_N=[40e3, 80e3])          # 6 cells, rpm outermost
    results = run_sweep(map_cell, cells, "out/map", workers=2)   # SweepResults
    results.rows          # [{"rpm": 40, "wob_N": 40e3, ..., "status": "done", "error": ""}, ...]

``cell_fn(cell) -> dict`` is a top-level (picklable) function that runs one
cell and returns one flat row of results. The runner:

* runs the cells on ``workers`` local processes (1: in this process), or on
  an existing Dask distributed cluster (``scheduler="tcp://host:8786"``,
  ``pip install downhole-dynamics[cluster]``);
* writes every finished cell at once to ``out_dir/cells.jsonl`` (one line per
  cell, flushed and synced: the cell, its status done / failed / interrupted,
  the error, its result row), and at the end ``out_dir/<table>.csv`` and
  ``summary.json``. A cell that did not finish is never presented as finished;
* with ``resume=True`` skips the cells ``cells.jsonl`` records as done (a
  changed ``settings`` dict is refused); without it a non-empty ``out_dir`` is
  refused, ``overwrite=True`` empties it first;
* stops on Ctrl-C (SIGINT) and SIGTERM: all workers are stopped (no orphan
  processes), every finished cell kept, the rest marked interrupted; the
  results come back with ``status = "interrupted"`` and ``exit_code`` 130 / 143
  (the CLIs exit with it; a library caller that should end on SIGTERM must
  check ``status`` itself: a second SIGTERM, after the sweep, ends the process);
* shows a tqdm bar on a terminal and, when stderr is not a terminal (logs,
  CI), one progress line every ``progress_interval`` seconds (cells done /
  total, elapsed, estimated remaining).

Rows are in the order of ``cells`` whatever the executor, so the table is the
same with 1 or N workers or on a cluster.
"""

from __future__ import annotations

import itertools
import json
import math
import multiprocessing
import os
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

from downhole_dynamics.analysis._cli import CliError, prepare_output_dir
from downhole_dynamics.results import Results, to_json_value, write_json, write_table

__all__ = ["run_sweep", "SweepResults", "grid", "read_record", "cell_key", "RECORD_FILE", "SETTINGS_FILE",
           "STATUSES", "DASK_MISSING"]

RECORD_FILE = "cells.jsonl"
SETTINGS_FILE = "sweep.json"
STATUSES = ("done", "failed", "interrupted")
DASK_MISSING = ("--scheduler needs Dask distributed, which is not installed: "
                "pip install 'downhole-dynamics[cluster]' (or: pip install 'dask[distributed]')")
PROGRESS_INTERVAL_S = 30.0       # one progress line per interval when stderr is not a terminal
EXIT_CODES = {signal.SIGINT: 130, signal.SIGTERM: 143}


# --------------------------------------------------------------------------------------
# Cells
# --------------------------------------------------------------------------------------

def grid(**axes: Sequence) -> list[dict]:
    """Every combination of the axes' values, the first axis outermost: ``grid(a=[1, 2], b=[3])``."""
    names = list(axes)
    values = [[_plain(v) for v in axes[name]] for name in names]
    return [dict(zip(names, combo)) for combo in itertools.product(*values)]


def _plain(value):
    """numpy scalars as Python numbers (cells go to JSON and to other processes)."""
    return value.item() if hasattr(value, "item") and not isinstance(value, (str, bytes)) else value


def cell_key(cell: Mapping) -> str:
    """The identity of a cell: its changes as canonical JSON."""
    return json.dumps(to_json_value(dict(cell)), sort_keys=True)


def read_record(path) -> dict[str, dict]:
    """The last entry per cell of a ``cells.jsonl`` (a line cut off by a crash is ignored)."""
    entries: dict[str, dict] = {}
    path = Path(path)
    if not path.exists():
        return entries
    for line in path.read_text().splitlines():
        try:
            entry = json.loads(line)
        except json.JSONDecodeError:
            continue                  # the last line of a killed run may be cut off
        if isinstance(entry, dict) and "cell" in entry and entry.get("status") in STATUSES:
            entries[cell_key(entry["cell"])] = entry
    return entries


# --------------------------------------------------------------------------------------
# Results
# --------------------------------------------------------------------------------------

class SweepResults(Results):
    """The rows of a sweep (cell keys, result keys, ``status``, ``error``) in the order of the cells."""

    def __init__(self, rows: list[dict], *, table: str = "sweep", status: str = "completed",
                 signum: int | None = None, elapsed_s: float = 0.0, workers: int = 1,
                 scheduler: str | None = None, out_dir: Path | None = None, settings: Mapping | None = None):
        self.rows = rows
        self.table = table
        self.status = status                 # completed | interrupted
        self.signum = signum
        self.elapsed_s = elapsed_s
        self.workers = workers
        self.scheduler = scheduler
        self.out_dir = out_dir
        self.settings = dict(settings or {})

    def __iter__(self):
        return iter(self.rows)

    def __len__(self) -> int:
        return len(self.rows)

    @property
    def exit_code(self) -> int:
        """0 when every cell is done, 1 if some failed, 130 / 143 after SIGINT / SIGTERM."""
        if self.status == "interrupted":
            return EXIT_CODES.get(self.signum, 130)
        return 0 if all(r["status"] == "done" for r in self.rows) else 1

    def count(self, status: str) -> int:
        return sum(r["status"] == status for r in self.rows)

    @property
    def done(self) -> list[dict]:
        return [r for r in self.rows if r["status"] == "done"]

    def columns(self) -> list[str]:
        names: list[str] = []
        for row in self.rows:
            for key in row:
                if key not in names and key not in ("status", "error"):
                    names.append(key)
        return names + ["status", "error"]

    def tables(self) -> dict:
        names = self.columns()
        return {self.table: {name: [row.get(name) for row in self.rows] for name in names}}

    def summary(self) -> dict:
        return {"cells": len(self.rows), **{status: self.count(status) for status in STATUSES},
                "status": self.status, "signal": self.signum, "elapsed_s": self.elapsed_s,
                "workers": self.workers, "scheduler": self.scheduler, "settings": self.settings}

    def message(self) -> str:
        """One line for the end of a CLI run."""
        text = (f"{self.count('done')} of {len(self.rows)} cells done, {self.count('failed')} failed, "
                f"{self.count('interrupted')} interrupted in {_duration(self.elapsed_s)}")
        if self.status == "interrupted":
            name = signal.Signals(self.signum).name if self.signum else "signal"
            text += f" (stopped by {name}; continue with --resume)"
        return text


# --------------------------------------------------------------------------------------
# Progress
# --------------------------------------------------------------------------------------

def _duration(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "?"
    seconds = int(round(seconds))
    hours, rest = divmod(seconds, 3600)
    minutes, secs = divmod(rest, 60)
    return f"{hours}h{minutes:02d}m{secs:02d}s" if hours else f"{minutes}m{secs:02d}s"


class _Progress:
    """tqdm on a terminal (or with ``progress=True``); otherwise a line every ``interval`` seconds
    (logs and CI see progress)."""

    def __init__(self, total: int, already: int, desc: str, progress: bool | None, interval: float):
        self.total, self.already, self.desc = total, already, desc or "sweep"
        self.finished = 0            # cells finished in this session (the rate ignores resumed cells)
        self.failed = 0
        self.started = time.monotonic()
        self.interval = interval
        self.last_line = self.started
        self.bar = None
        self.lines = False
        if progress is False:
            return
        if progress is True or sys.stderr.isatty():
            from tqdm import tqdm
            self.bar = tqdm(total=total, initial=already, desc=self.desc, unit="cell", file=sys.stderr)
        else:
            self.lines = True

    def line(self) -> str:
        elapsed = time.monotonic() - self.started
        left = self.total - self.already - self.finished
        remaining = elapsed / self.finished * left if self.finished else math.inf
        failed = f", {self.failed} failed" if self.failed else ""
        return (f"{self.desc}: {self.already + self.finished}/{self.total} cells{failed}, "
                f"elapsed {_duration(elapsed)}, remaining ~{_duration(remaining) if left else '0m00s'}")

    def update(self, status: str) -> None:
        self.finished += 1
        self.failed += status == "failed"
        if self.bar is not None:
            self.bar.update(1)
        self.tick()

    def tick(self, force: bool = False) -> None:
        now = time.monotonic()
        if self.lines and (force or now - self.last_line >= self.interval):
            print(self.line(), file=sys.stderr, flush=True)
            self.last_line = now

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
        elif self.lines:
            self.tick(force=True)


# --------------------------------------------------------------------------------------
# Signals
# --------------------------------------------------------------------------------------

class _StopFlag:
    """SIGINT / SIGTERM set a flag the runner polls; while a cell runs in this process the
    signal also raises KeyboardInterrupt into it (and that cell is marked interrupted)."""

    def __init__(self):
        self.signum: int | None = None
        self.in_cell = False
        self.previous: dict[int, Any] = {}

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():
            for signum in (signal.SIGINT, signal.SIGTERM):
                self.previous[signum] = signal.signal(signum, self._handle)
        return self

    def __exit__(self, *exc):
        for signum, handler in self.previous.items():
            signal.signal(signum, handler)
        return False

    def _handle(self, signum, frame):
        first = self.signum is None
        if first:
            self.signum = signum
        if self.in_cell and first:
            raise KeyboardInterrupt


def _worker_init(parent: int):
    """Local worker processes leave SIGINT to the parent (Ctrl-C reaches the whole process
    group): the parent decides, and stops them with SIGTERM/SIGKILL. On Linux a worker also
    gets SIGTERM when the parent dies however it dies (even SIGKILL): no orphan keeps running."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if sys.platform.startswith("linux"):
        import ctypes
        try:
            ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGTERM))      # 1 = PR_SET_PDEATHSIG
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent:         # the parent died before the line above
        os._exit(1)


# --------------------------------------------------------------------------------------
# The runner
# --------------------------------------------------------------------------------------

def _entry(index: int, cell: dict, status: str, result: Mapping | None = None, error: str = "",
           wall_s: float | None = None) -> dict:
    return {"index": index, "cell": cell, "status": status, "error": error,
            "result": dict(result or {}), "wall_s": wall_s}


def _row(entry: dict) -> dict:
    row = dict(entry["cell"])
    if entry["status"] == "done":
        row.update(entry["result"])
    row["status"] = entry["status"]
    row["error"] = entry["error"]
    return row


def _error_text(error: BaseException) -> str:
    text = str(error).strip().splitlines()
    return f"{type(error).__name__}: {text[0] if text else ''}".strip()


def _json_default(value):
    if hasattr(value, "tolist"):            # numpy scalars and arrays
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"{type(value).__name__} is not JSON serializable")


class _Record:
    """``cells.jsonl``: one line per finished cell, flushed and synced at once."""

    def __init__(self, out_dir: Path | None):
        self.handle = None
        if out_dir is not None:
            self.handle = open(out_dir / RECORD_FILE, "a", encoding="utf-8")

    def write(self, entry: dict) -> None:
        if self.handle is None:
            return
        # Python's JSON keeps inf and nan (Infinity, NaN): a resumed row equals the fresh one
        self.handle.write(json.dumps(entry, default=_json_default) + "\n")
        self.handle.flush()
        os.fsync(self.handle.fileno())

    def close(self):
        if self.handle is not None:
            self.handle.close()


def _check_settings(out_dir: Path, settings: Mapping, resume: bool, *, file: str = SETTINGS_FILE,
                    what: str = "the finished cells were") -> None:
    """Refuse a resume whose settings differ from the saved ones (one line); save them."""
    path = out_dir / file
    wanted = to_json_value(dict(settings))
    if resume and path.exists():
        try:
            before = json.loads(path.read_text()).get("settings", {})
        except (json.JSONDecodeError, AttributeError):
            before = None
        if before != wanted:
            changed = sorted(k for k in set(before or {}) | set(wanted) if (before or {}).get(k) != wanted.get(k))
            raise CliError(f"--resume {out_dir}: {what} run with other settings "
                           f"({', '.join(changed) or 'unreadable ' + file}); use a new --out or --overwrite")
    write_json(path, {"settings": wanted})


def run_sweep(cell_fn: Callable[[dict], dict], cells: Sequence[Mapping], out_dir=None, *, workers: int = 1,
              scheduler: str | None = None, resume: bool = False, overwrite: bool = False, desc: str = "",
              settings: Mapping | None = None, table: str = "sweep", progress: bool | None = None,
              progress_interval: float | None = None, results_type: type = SweepResults,
              poll_s: float = 0.1) -> SweepResults:
    """Run ``cell_fn`` on every cell; see the module docstring.

    ``settings`` are the fixed arguments of the study (the same for every
    cell, e.g. ``t_final_s``); they are stored beside the record and a resume
    with other settings is refused. ``table`` names the CSV
    (``<table>.csv``). ``results_type`` is the :class:`SweepResults`
    subclass to return (its figures). ``progress``: None = automatic,
    False = silent.
    """
    cells = [{k: _plain(v) for k, v in dict(cell).items()} for cell in cells]
    if not cells:
        raise CliError("the sweep has no cells")
    keys = [cell_key(cell) for cell in cells]
    if len(set(keys)) != len(keys):
        raise CliError("the sweep lists a cell more than once")
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise CliError(f"workers = {workers!r}: must be an integer >= 1")
    settings = dict(settings or {})
    client = None
    if scheduler is not None:
        try:
            from dask.distributed import Client
        except ImportError:
            raise CliError(DASK_MISSING) from None
        try:
            client = Client(scheduler, timeout="20s", set_as_default=False)
        except (OSError, TimeoutError, ValueError) as error:
            raise CliError(f"--scheduler {scheduler}: cannot connect ({error})") from None
    if out_dir is not None:
        out_dir = prepare_output_dir(out_dir, resume=resume, overwrite=overwrite)
        _check_settings(out_dir, settings, resume)
    entries: dict[int, dict] = {}
    if resume and out_dir is not None:
        recorded = read_record(out_dir / RECORD_FILE)
        for index, key in enumerate(keys):
            entry = recorded.get(key)
            if entry is not None and entry["status"] == "done":
                entries[index] = {**entry, "index": index}
    todo = [i for i in range(len(cells)) if i not in entries]
    if progress_interval is None:
        progress_interval = float(os.environ.get("DOWNHOLE_PROGRESS_INTERVAL", PROGRESS_INTERVAL_S))
    bar = _Progress(len(cells), len(entries), desc, progress, progress_interval)
    record = _Record(out_dir)
    started = time.monotonic()

    def finish(entry: dict) -> None:
        entries[entry["index"]] = entry
        record.write(entry)
        bar.update(entry["status"])

    stop = _StopFlag()
    try:
        with stop:
            if client is not None:
                _run_dask(client, cell_fn, cells, todo, finish, stop, bar, poll_s)
            elif workers == 1 or len(todo) <= 1:
                _run_here(cell_fn, cells, todo, finish, stop)
            else:
                _run_pool(cell_fn, cells, todo, finish, stop, bar, workers, poll_s)
            # the rest (not started, or running when the signal came) are interrupted, not finished
            for index in todo:
                if index not in entries:
                    entry = _entry(index, cells[index], "interrupted",
                                   error=f"stopped by {signal.Signals(stop.signum).name}" if stop.signum else "")
                    entries[index] = entry
                    record.write(entry)
    finally:
        bar.close()
        record.close()
        if client is not None:
            client.close()
    rows = [_row(entries[i]) for i in range(len(cells))]
    results = results_type(rows, table=table, status="interrupted" if stop.signum else "completed",
                           signum=stop.signum, elapsed_s=time.monotonic() - started,
                           workers=workers, scheduler=scheduler, out_dir=out_dir, settings=settings)
    if out_dir is not None:
        for name, columns in results.tables().items():
            write_table(out_dir / f"{name}.csv", columns)
        write_json(out_dir / "summary.json", results.summary())
    return results


def _run_here(cell_fn, cells, todo, finish, stop: _StopFlag) -> None:
    for index in todo:
        if stop.signum:
            return
        start = time.perf_counter()
        try:
            stop.in_cell = True
            try:
                result = cell_fn(cells[index])
            finally:
                stop.in_cell = False
        except KeyboardInterrupt:
            return
        except Exception as error:           # noqa: BLE001 - a failed cell is recorded, the sweep goes on
            finish(_entry(index, cells[index], "failed", error=_error_text(error),
                          wall_s=time.perf_counter() - start))
            continue
        if stop.signum:          # the signal came while the cell ran: whatever it returned is cut short
            return
        finish(_entry(index, cells[index], "done", result, wall_s=time.perf_counter() - start))


def _collect(futures: dict, finish, cells, started: dict) -> None:
    for future in [f for f in futures if f.done()]:
        index = futures.pop(future)
        wall = time.perf_counter() - started[index]
        try:
            result = future.result()
        except Exception as error:           # noqa: BLE001
            finish(_entry(index, cells[index], "failed", error=_error_text(error), wall_s=wall))
            continue
        finish(_entry(index, cells[index], "done", result, wall_s=wall))


def _run_pool(cell_fn, cells, todo, finish, stop: _StopFlag, bar: _Progress, workers: int, poll_s: float) -> None:
    from concurrent.futures import ProcessPoolExecutor
    # spawn, not fork: pydrake runs threads, and forking a threaded process can deadlock
    pool = ProcessPoolExecutor(max_workers=min(workers, len(todo)), mp_context=multiprocessing.get_context("spawn"),
                               initializer=_worker_init, initargs=(os.getpid(),))
    started = {}
    futures = {}
    try:
        for index in todo:
            started[index] = time.perf_counter()
            futures[pool.submit(cell_fn, cells[index])] = index
        while futures and not stop.signum:
            _collect(futures, finish, cells, started)
            bar.tick()
            time.sleep(poll_s)
        _collect(futures, finish, cells, started)       # cells that finished as the signal came are kept
    finally:
        if stop.signum or futures:
            _stop_pool(pool)
        else:
            pool.shutdown(wait=True)


def _stop_pool(pool) -> None:
    """Stop every worker now: cancel what has not started, terminate what runs, reap all."""
    processes = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        if process.is_alive():
            process.terminate()
    deadline = time.monotonic() + 10.0
    for process in processes:
        process.join(max(0.0, deadline - time.monotonic()))
        if process.is_alive():
            process.kill()
            process.join(5.0)


def _run_dask(client, cell_fn, cells, todo, finish, stop: _StopFlag, bar: _Progress, poll_s: float) -> None:
    started = {}
    futures = {}
    for index in todo:
        started[index] = time.perf_counter()
        futures[client.submit(cell_fn, cells[index], pure=False)] = index
    try:
        while futures and not stop.signum:
            _collect(futures, finish, cells, started)
            bar.tick()
            time.sleep(poll_s)
        _collect(futures, finish, cells, started)
    finally:
        if futures:
            client.cancel(list(futures), force=True)
