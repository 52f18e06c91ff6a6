"""The sweep runner: every cell recorded with its status, resume, refusal of a used folder,
the same rows on 1 or 2 processes and on a Dask cluster, and Ctrl-C / SIGTERM on a map and a
wireline study (finished cells kept, the rest marked, no worker left alive)."""

import json
import math
import os
import re
import signal
import sys
import time
from pathlib import Path

import pytest

from downhole_dynamics.analysis import stick_slip_map
from downhole_dynamics.analysis._cli import CliError, prepare_output_dir
from downhole_dynamics.analysis.sweep import RECORD_FILE, grid, read_record, run_sweep
from tests.cli_interrupts import interrupt_when, wait_for

ROOT = Path(__file__).resolve().parents[1]
CALLS = []


def square_or_fail(cell):
    """A cell that computes x^2 and fails for negative x (its error must be recorded)."""
    CALLS.append(cell["x"])
    if cell["x"] < 0:
        raise ValueError(f"x = {cell['x']} must be >= 0")
    return {"x_squared": cell["x"] ** 2, "label": f"x={cell['x']}"}


def test_rows_follow_the_cells_and_failures_are_recorded(tmp_path):
    cells = grid(x=[2.0, -1.0, 3.0], y=["a"])
    assert cells == [{"x": 2.0, "y": "a"}, {"x": -1.0, "y": "a"}, {"x": 3.0, "y": "a"}]
    results = run_sweep(square_or_fail, cells, tmp_path / "out", progress=False)
    assert [r["status"] for r in results.rows] == ["done", "failed", "done"]
    assert [r.get("x_squared") for r in results.rows] == [4.0, None, 9.0]
    assert results.rows[1]["error"] == "ValueError: x = -1.0 must be >= 0"
    assert results.exit_code == 1 and results.status == "completed"
    # every cell is on disk with the scenario it ran, whatever the status
    lines = [json.loads(line) for line in (tmp_path / "out" / RECORD_FILE).read_text().splitlines()]
    assert sorted(line["cell"]["x"] for line in lines) == [-1.0, 2.0, 3.0]
    header = (tmp_path / "out" / "sweep.csv").read_text().splitlines()[0]
    assert header == "x,y,x_squared,label,status,error"


def test_a_used_folder_is_refused_resume_skips_done_cells_and_checks_settings(tmp_path):
    out = tmp_path / "out"
    cells = grid(x=[1.0, -2.0, 4.0])
    run_sweep(square_or_fail, cells, out, progress=False, settings={"t_final_s": 1.0})
    with pytest.raises(CliError, match="folder exists and is not empty; --resume to continue it, --overwrite"):
        run_sweep(square_or_fail, cells, out, progress=False, settings={"t_final_s": 1.0})
    CALLS.clear()
    resumed = run_sweep(square_or_fail, cells, out, resume=True, progress=False, settings={"t_final_s": 1.0})
    assert CALLS == [-2.0]                       # only the cell that did not finish runs again
    assert [r.get("x_squared") for r in resumed.rows] == [1.0, None, 16.0]
    with pytest.raises(CliError, match=r"other settings \(t_final_s\)"):
        run_sweep(square_or_fail, cells, out, resume=True, progress=False, settings={"t_final_s": 2.0})
    CALLS.clear()
    run_sweep(square_or_fail, cells, out, overwrite=True, progress=False, settings={"t_final_s": 2.0})
    assert CALLS == [1.0, -2.0, 4.0]             # --overwrite starts afresh
    assert len(read_record(out / RECORD_FILE)) == 3


@pytest.mark.parametrize("make, message", [
    (lambda p: p.write_text("x") and p, "is a file, not a folder"),
    (lambda p: (p.write_text("x"), p / "below")[1], "is a file, not a folder"),
    (lambda p: "", "give an output folder"),
])
def test_bad_out_is_refused_before_anything_runs(tmp_path, make, message):
    target = make(tmp_path / "taken")
    with pytest.raises(CliError, match=message):
        prepare_output_dir(target)


def test_unwritable_out_is_refused(tmp_path):
    # root writes into a read-only folder, so the test uses /proc, where nobody creates folders
    locked = tmp_path / "locked"
    locked.mkdir(mode=0o500)
    target = Path("/proc/downhole_sweep_test") if os.geteuid() == 0 else locked / "out"
    with pytest.raises(CliError, match="cannot write there"):
        prepare_output_dir(target)


def test_out_checks_come_before_the_map_runs(tmp_path, capsys):
    from downhole_dynamics.analysis._cli import run
    used = tmp_path / "used"
    used.mkdir()
    (used / "old.csv").write_text("1\n")
    code = run(stick_slip_map.main, ["--rpm", "30:140:2", "--wob", "5e3:50e3:2", "--out", str(used)])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "not empty" in err
    assert sorted(p.name for p in used.iterdir()) == ["old.csv"]


def _same(a, b):
    """Rows equal, NaN equal to NaN (a failed metric is NaN in every executor)."""
    assert a.keys() == b.keys()
    for key in a:
        if isinstance(a[key], float) and math.isnan(a[key]):
            assert isinstance(b[key], float) and math.isnan(b[key]), key
        else:
            assert a[key] == b[key], key


@pytest.mark.slow
def test_map_is_the_same_on_one_and_two_processes_and_on_a_dask_cluster(tmp_path):
    distributed = pytest.importorskip("distributed")
    # the cells are independent deterministic runs: the executor may change the order they finish in,
    # never a number (bitwise: the same code on the same inputs, single-threaded BLAS in every worker)
    args = dict(bit="stribeck", rpms=[30.0, 140.0], wobs=[5e3, 50e3], t_final=0.5, progress=False)
    one = stick_slip_map.stick_slip_map(workers=1, **args)
    two = stick_slip_map.stick_slip_map(workers=2, out_dir=tmp_path / "two", **args)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        dask = stick_slip_map.stick_slip_map(scheduler=cluster.scheduler_address, **args)
    assert [r["status"] for r in one.rows] == ["done"] * 4
    for a, b, c in zip(one.rows, two.rows, dask.rows):
        _same(a, b)
        _same(a, c)


def test_scheduler_without_dask_says_how_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "dask.distributed", None)      # as if the extra were not installed
    with pytest.raises(CliError, match=r"pip install 'downhole-dynamics\[cluster\]'"):
        run_sweep(square_or_fail, grid(x=[1.0]), scheduler="tcp://127.0.0.1:1", progress=False)


# --------------------------------------------------------------------------------------
# Interrupting a study in a subprocess, as a user would (Ctrl-C reaches the whole process
# group; `kill` sends SIGTERM to the main process only)
# --------------------------------------------------------------------------------------

def _descendants(pid: int) -> set[int]:
    parents = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        parents.setdefault(int(fields[1]), []).append(int(stat.parent.name))
    found, todo = set(), [pid]
    while todo:
        for child in parents.get(todo.pop(), []):
            found.add(child)
            todo.append(child)
    return found


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _done_count(record: Path) -> int:
    return sum(entry["status"] == "done" for entry in read_record(record).values())


def _interrupt(command, out: Path, signum: int, done_before_signal: int = 1):
    """Start ``command``, send ``signum`` once ``done_before_signal`` cells are recorded; return
    (exit code, stderr, worker pids seen)."""
    env = {**os.environ, "MPLBACKEND": "Agg", "DOWNHOLE_PROGRESS_INTERVAL": "1"}
    returncode, stderr, workers = interrupt_when(
        command, ROOT, env, lambda: _done_count(out / RECORD_FILE) >= done_before_signal,
        f"{done_before_signal} finished cell(s)", signum, before_signal=lambda proc: _descendants(proc.pid))
    wait_for(lambda: not any(_alive(pid) for pid in workers), 30, "the workers to exit")
    return returncode, stderr, workers


@pytest.mark.slow
@pytest.mark.parametrize("signum, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_interrupted_map_keeps_finished_cells_marks_the_rest_and_resumes(tmp_path, signum, code):
    out = tmp_path / "map"
    argv = ["--bit", "stribeck", "--rpm", "30:140:3", "--wob", "5e3:50e3:2", "--t-final", "0.5", "--workers", "2",
            "--out", str(out)]
    returncode, stderr, workers = _interrupt([sys.executable, str(ROOT / "analysis" / "stick_slip_map.py"), *argv],
                                             out, signum)
    assert returncode == code, stderr
    assert len(workers) >= 2                   # the pool really ran in other processes, all gone now
    record = read_record(out / RECORD_FILE)
    assert len(record) == 6 and {e["status"] for e in record.values()} <= {"done", "interrupted"}
    done = {key: e for key, e in record.items() if e["status"] == "done"}
    assert 1 <= len(done) < 6
    assert all(set(e["result"]) >= {"ssi", "rop_m_per_h", "mse_Pa"} for e in done.values())
    assert all(not e["result"] for e in record.values() if e["status"] == "interrupted")
    with open(out / "map.csv") as handle:
        statuses = [line.rsplit(",", 2)[1] for line in handle.read().splitlines()[1:]]
    assert sorted(statuses) == sorted(e["status"] for e in record.values())
    # progress shows in a log (stderr is a pipe here): cells done / total, elapsed, remaining
    assert re.search(r"map: \d/6 cells, elapsed \dm\d\ds, remaining ~", stderr), stderr
    # --resume runs only the cells that were not done and keeps the others as they were
    lines_before = len((out / RECORD_FILE).read_text().splitlines())
    assert stick_slip_map.main(argv + ["--resume"]) == 0
    lines = [json.loads(line) for line in (out / RECORD_FILE).read_text().splitlines()[lines_before:]]
    assert len(lines) == 6 - len(done) and all(line["status"] == "done" for line in lines)
    final = read_record(out / RECORD_FILE)
    assert all(final[key] == entry for key, entry in done.items())


STUDY = """base = "thesis_wireline"
elongation_coefficient_mm_kN_km = 136.7
"""
RUN = """[[run]]
name = "{name}"
section = "bare"
overrides = {{ centralizer = {{ count = 0 }}, tool_string = {{ coated = {coated} }}, cable = {{ depth_ft = 5000.0 }}, \
run = {{ t_final_s = {t_final}, start_nose_md_ft = 250.0 }} }}
"""


@pytest.mark.slow
@pytest.mark.parametrize("signum, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_interrupted_wireline_study_keeps_only_complete_runs(tmp_path, signum, code):
    t_final = 1.0
    study = tmp_path / "study.toml"
    names = ["steel_a", "coated_a", "steel_b", "coated_b"]
    study.write_text(STUDY + "".join(RUN.format(name=n, coated=str("coated" in n).lower(), t_final=t_final)
                                     for n in names))
    out = tmp_path / "out"
    command = [sys.executable, str(ROOT / "analysis" / "wireline_study.py"), "--study-file", str(study),
               "--no-table1", "--jobs", "2", "--out", str(out)]
    returncode, stderr, _ = _interrupt(command, out, signum)
    assert returncode == code, stderr
    record = read_record(out / RECORD_FILE)
    done = sorted(e["cell"]["run"] for e in record.values() if e["status"] == "done")
    assert 1 <= len(done) < len(names)
    # a run folder exists only for a finished run, and its tension.csv reaches the end of the run
    # (a cut-short run used to leave a tension.csv ending early that looked complete)
    assert sorted(p.name for p in out.iterdir() if p.is_dir()) == done
    for name in done:
        last = (out / name / "tension.csv").read_text().splitlines()[-1]
        assert float(last.split(",")[0]) == pytest.approx(t_final, abs=1e-9)
    summary = (out / "summary.csv").read_text().splitlines()
    assert sorted(line.split(",")[0] for line in summary[1:]) == done
    time.sleep(2.0)                             # no orphan writes anything after the exit
    assert sorted(p.name for p in out.iterdir() if p.is_dir()) == done
