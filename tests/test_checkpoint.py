"""Resumable runs: simulate()'s checkpoints and analysis/drillstring.py --resume.

A run resumed from a checkpoint is the straight run with the same checkpoints: the same steps,
events, log and final state to the bit (both go on from the checkpoint in a new Simulator and
context, the integrator restarted at the last step's size). Against a run without checkpoints
only the steps after each restart differ, within the integrator's accuracy. Each checkpoint
carries the log since the one before; joined they are the whole log. The CLI keeps its
checkpoint (the state) and the log as append-only segments, and a summary that says partial
when it is stopped, refuses a resume with other options, and continues to the same result,
also when it was cut between writing a segment and the checkpoint that counts it.
"""

import csv
import json
import os
import pickle
import shutil
import signal
import sys
from pathlib import Path

import numpy as np
import pytest

from downhole_dynamics.analysis import drillstring
from downhole_dynamics.analysis._cli import run
from downhole_dynamics.diagrams.drillstring import build_drillstring, load_drillstring_scenario, run_drillstring
from downhole_dynamics.diagrams.simulate import SimulationCheckpoint
from tests.cli_interrupts import interrupt_when

ROOT = Path(__file__).resolve().parents[1]


def _events(res):
    return [(e.t, e.contact, e.from_mode, e.to_mode) for e in res.events]


def _assert_identical(straight, resumed):
    assert _events(resumed) == _events(straight)
    np.testing.assert_array_equal(resumed.t, straight.t)
    assert set(resumed.signals) == set(straight.signals)
    for name, values in straight.signals.items():
        np.testing.assert_array_equal(resumed.signals[name], values, err_msg=name)
    assert resumed.modes == straight.modes
    for key in ("steps", "derivative_evaluations", "t_end", "events"):
        assert resumed.stats[key] == straight.stats[key], key


def _split_and_resume(scenario, t_final, every, resume_index, **options):
    """(plain run, straight run with checkpoints, run resumed from checkpoint resume_index in a
    fresh build, the checkpoints) of ``scenario``."""
    built = build_drillstring(scenario)
    plain = run_drillstring(scenario, t_final=t_final, built=built, progress=False, **options)
    saved = []
    straight = run_drillstring(scenario, t_final=t_final, built=built, progress=False, checkpoint_every=every,
                               on_checkpoint=saved.append, **options)
    # each checkpoint holds the log since the one before: joined, as the CLI reads them from disk
    checkpoint = pickle.loads(pickle.dumps(SimulationCheckpoint.join(saved[:resume_index + 1])))
    resumed = run_drillstring(scenario, t_final=t_final, built=build_drillstring(scenario), progress=False,
                              checkpoint_every=every, resume_from=checkpoint, **options)
    return plain, straight, resumed, saved


def test_lumped_run_resumed_from_a_checkpoint_is_the_straight_run():
    """Table 3, 3 s (bit stick and contact events), checkpoints every 1 s, resumed from the one at
    1 s: identical to the straight run; against the run without checkpoints the same events (the
    steps there sit at the 0.8 ms cap, so the restart at the last step's size changes nothing)."""
    table3 = load_drillstring_scenario("thesis_table3")
    plain, straight, resumed, saved = _split_and_resume(table3, 3.0, 1.0, 0, log_period=1e-3)
    assert [round(c.t) for c in saved] == [1, 2]
    assert sum(e.t > saved[0].t for e in straight.events) >= 5        # the resumed part has events
    _assert_identical(straight, resumed)
    assert resumed.stats["checkpoints"] == 2 and resumed.stats["resumed_from_s"] == saved[0].t
    assert [e[1:] for e in _events(plain)] == [e[1:] for e in _events(straight)]
    np.testing.assert_allclose([e.t for e in straight.events], [e.t for e in plain.events], rtol=0, atol=1e-6)


def test_checkpoints_carry_the_log_since_the_one_before_and_join_to_the_whole_log():
    """Table 3, 3 s, checkpoints every 0.5 s: each checkpoint's log starts where the one before
    ended (first_sample / first_event), so saving them costs their new rows only; joined they are
    the straight run's log up to their time, and a resume from the joined fourth (2 s) gives the
    straight run to the bit. A later checkpoint on its own (not the whole log) is refused."""
    from downhole_dynamics.validation import ParameterError
    table3 = load_drillstring_scenario("thesis_table3")
    plain, straight, resumed, saved = _split_and_resume(table3, 3.0, 0.5, 3, log_period=1e-3)
    assert len(saved) == 5 and 2.0 <= saved[3].t < 2.001           # (steps at the 0.8 ms cap)
    _assert_identical(straight, resumed)
    ends = np.cumsum([len(c.times) for c in saved])
    assert [c.first_sample for c in saved] == [0, *ends[:-1]]
    assert [c.first_event for c in saved] == [0, *np.cumsum([len(c.events) for c in saved])[:-1]]
    for before, checkpoint in zip([None, *saved], saved):        # each holds its own interval's samples
        assert checkpoint.times and checkpoint.times[-1] <= checkpoint.t
        assert before is None or checkpoint.times[0] > before.t
    whole = SimulationCheckpoint.join(saved)
    n = len(whole.times)
    np.testing.assert_array_equal(whole.times, straight.t[:n])
    assert whole.times[-1] <= saved[-1].t < straight.t[n]
    assert _events(whole) == [e for e in _events(straight) if e[0] <= saved[-1].t]
    # (the joined samples themselves are the first rows of the resumed run's, checked identical above)
    assert all(len(rows) == n for rows in whole.samples.values())
    assert all(modes == straight.modes[label][:n] for label, modes in whole.mode_samples.items())
    with pytest.raises(ParameterError, match="join"):
        run_drillstring(table3, t_final=3.0, progress=False, checkpoint_every=0.5, resume_from=saved[3])
    with pytest.raises(ParameterError, match="not the next"):
        SimulationCheckpoint.join([saved[0], saved[2]])


def test_fem_run_with_rolling_resumed_from_a_checkpoint_is_the_straight_run():
    """Table 6 FEM (bit, gravity, seven contacts), the node-6 stabilizer started rolling against
    the wall: 12 ms with checkpoints every 4 ms, resumed from the first (in rolling, before it
    slides back and rolls again). Identical to the straight run, to the bit; against the run
    without checkpoints the same events within 1e-8 s (event accuracy 1e-7: isolation window
    1e-9 s) and the final state within 1e-6 (the integrator's accuracy is 1e-7)."""
    table6 = load_drillstring_scenario("thesis_table6")
    R, c = table6.bha.contact_radius(6)
    lateral = {6: (c + 2.5e-3, 0.0, 0.0, -R * table6.speed)}
    plain, straight, resumed, saved = _split_and_resume(table6, 0.012, 0.004, 0, log_period=2e-4, lateral=lateral)
    after = [e for e in straight.events if e.t > saved[0].t]
    assert [e.to_mode for e in after][:1] == ["sliding_negative"] and "rolling" in [e.to_mode for e in after]
    _assert_identical(straight, resumed)
    assert [e[1:] for e in _events(plain)] == [e[1:] for e in _events(straight)]
    np.testing.assert_allclose([e.t for e in straight.events], [e.t for e in plain.events], rtol=0, atol=1e-8)
    np.testing.assert_allclose(straight["state"][-1], plain["state"][-1], rtol=0, atol=1e-6)


def test_a_checkpoint_of_another_diagram_is_refused():
    from downhole_dynamics.validation import ParameterError
    table3 = load_drillstring_scenario("thesis_table3")
    saved = []
    run_drillstring(table3, t_final=0.02, progress=False, checkpoint_every=0.01, on_checkpoint=saved.append)
    table6 = load_drillstring_scenario("thesis_table6")
    with pytest.raises(ParameterError, match="another diagram|logged"):
        run_drillstring(table6, t_final=0.03, progress=False, resume_from=saved[0])
    with pytest.raises(ParameterError, match="nothing is left"):
        run_drillstring(table3, t_final=0.005, progress=False, resume_from=saved[0])


# ------------------------------------------------------------------------------ the CLI
LUMPED = ["--model", "lumped", "--no-meshcat", "--no-plots"]


def test_resume_with_other_options_is_refused_in_one_line(tmp_path, capsys):
    """A resume must run what was saved: another --t-final, another --checkpoint-every or an
    edited scenario file (same name, another value) is refused with one line, exit 2."""
    from downhole_dynamics.diagrams.drillstring import SCENARIO_DIR
    edited = tmp_path / "thesis_table3.toml"
    edited.write_text((SCENARIO_DIR / "thesis_table3.toml").read_text().replace("pipe_radius_in = 3.5",
                                                                              "pipe_radius_in = 3.4"))
    out = tmp_path / "run"
    assert run(drillstring.main, LUMPED + ["--t-final", "0.02", "--out", str(out)]) == 0
    capsys.readouterr()
    for changed, key in ((["--t-final", "0.03"], "t_final_s"),
                         (["--t-final", "0.02", "--checkpoint-every", "0.01"], "checkpoint_every_s"),
                         (["--t-final", "0.02", "--scenario", str(edited)], "scenario_digest")):
        code = run(drillstring.main, LUMPED + changed + ["--out", str(out), "--resume"])
        err = capsys.readouterr().err.strip()
        assert code == 2 and len(err.splitlines()) == 1 and key in err, err
    # the same options: already completed, nothing run again
    assert run(drillstring.main, LUMPED + ["--t-final", "0.02", "--out", str(out), "--resume"]) == 0
    assert "already completed" in capsys.readouterr().out


@pytest.mark.slow
@pytest.mark.parametrize("signum, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_interrupted_cli_run_says_partial_and_resumes_to_the_straight_result(tmp_path, signum, code):
    """Ctrl-C (SIGINT to the process group) or SIGTERM after the first checkpoint: exit 130 / 143, checkpoint.pkl kept, summary.json "partial"
    (never "completed") with the time reached, the outputs so far written. --resume continues to
    the end: the events of the straight run with the same checkpoints (the resume restarts the
    integrator once more, at the signal's step end)."""
    argv = LUMPED + ["--t-final", "12", "--checkpoint-every", "0.5"]
    straight, stopped = tmp_path / "straight", tmp_path / "stopped"
    assert run(drillstring.main, argv + ["--out", str(straight)]) == 0
    env = {**os.environ, "MPLBACKEND": "Agg"}
    returncode, stderr, _ = interrupt_when([sys.executable, str(ROOT / "analysis" / "drillstring.py"), *argv, "--out", str(stopped)],
                                           ROOT, env, lambda: (stopped / drillstring.CHECKPOINT_FILE).exists(),
                                           "the first checkpoint", signum, timeout=300)
    assert returncode == code, stderr
    assert "--resume" in stderr
    summary = json.loads((stopped / "summary.json").read_text())
    assert summary["status"] == "partial" and 0.5 <= summary["t_end_s"] < 12.0
    assert (stopped / drillstring.CHECKPOINT_FILE).exists() and (stopped / "timeseries.csv").exists()
    rows = list(csv.reader(open(stopped / "timeseries.csv")))
    assert float(rows[-1][0]) == pytest.approx(summary["t_end_s"])

    assert run(drillstring.main, argv + ["--out", str(stopped), "--resume"]) == 0
    summary = json.loads((stopped / "summary.json").read_text())
    assert summary["status"] == "completed" and summary["t_end_s"] == pytest.approx(12.0)
    assert not (stopped / drillstring.CHECKPOINT_FILE).exists()
    events = [list(csv.reader(open(folder / "events.csv"))) for folder in (straight, stopped)]
    assert [row[1:] for row in events[1]] == [row[1:] for row in events[0]]
    np.testing.assert_allclose([float(r[0]) for r in events[1][1:]], [float(r[0]) for r in events[0][1:]],
                               rtol=0, atol=1e-6)


class _Cut(Exception):
    """The process dying (SIGKILL, power cut) at a given file write, in-process."""


def _cut_at_checkpoint(monkeypatch, argv, cut_at: int) -> list[tuple[str, int]]:
    """Run the CLI with ``argv`` and stop it (_Cut) as it is about to write the ``cut_at``-th
    checkpoint.pkl, after that checkpoint's log segment: ``(file name, bytes)`` of every file
    written until then."""
    write, written = drillstring._write_atomically, []

    def write_or_die(path, data):
        if path.name == drillstring.CHECKPOINT_FILE and sum(name == path.name for name, _ in written) + 1 == cut_at:
            raise _Cut
        written.append((path.name, len(data)))
        write(path, data)

    with monkeypatch.context() as patch:
        patch.setattr(drillstring, "_write_atomically", write_or_die)
        with pytest.raises(_Cut):
            drillstring.main(argv)
    return written


def _assert_same_outputs(straight: Path, resumed: Path):
    for name in ("timeseries.csv", "events.csv"):
        assert (resumed / name).read_bytes() == (straight / name).read_bytes(), name
    summaries = [json.loads((folder / "summary.json").read_text()) for folder in (straight, resumed)]
    for summary in summaries:
        assert summary.pop("wall_time_s") > 0 and summary["status"] == "completed"
    assert summaries[1] == summaries[0]


def test_run_cut_between_a_log_segment_and_its_checkpoint_resumes_to_the_straight_outputs(tmp_path, monkeypatch,
                                                                                         capsys):
    """The process dies after writing the third checkpoint's log segment, before its
    checkpoint.pkl: the folder holds the checkpoint at 1 s, which counts two segments, and a
    third it does not count. A resume with other settings is refused (exit 2, nothing touched);
    the resume with the same ones ignores (deletes) the extra segment, runs 1 -> 3 s and writes
    timeseries.csv and events.csv byte for byte those of the straight run, the same summary
    (but the wall time); the checkpoint and its segments are gone. Each checkpoint.pkl holds
    the state only: smaller than any log segment, not growing with the log."""
    argv = LUMPED + ["--t-final", "3", "--checkpoint-every", "0.5"]
    straight, cut = tmp_path / "straight", tmp_path / "cut"
    assert run(drillstring.main, argv + ["--out", str(straight)]) == 0
    assert not (straight / drillstring.CHECKPOINT_FILE).exists()
    assert not (straight / drillstring.CHECKPOINT_LOG_DIR).exists()
    written = _cut_at_checkpoint(monkeypatch, argv + ["--out", str(cut)], cut_at=3)
    log = cut / drillstring.CHECKPOINT_LOG_DIR
    assert sorted(p.name for p in log.iterdir()) == [f"segment_{i:05d}.pkl" for i in range(3)]
    states = [size for name, size in written if name == drillstring.CHECKPOINT_FILE]
    segments = [size for name, size in written if name.startswith("segment_")]
    assert len(states) == 2 and len(segments) == 3 and max(states) < min(segments)
    summary = json.loads((cut / "summary.json").read_text())
    assert summary["status"] == "partial" and 1.0 <= summary["t_end_s"] < 1.001
    capsys.readouterr()

    code = run(drillstring.main, LUMPED + ["--t-final", "3", "--checkpoint-every", "0.25", "--out", str(cut), "--resume"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "checkpoint_every_s" in err, err
    assert len(list(log.iterdir())) == 3

    assert run(drillstring.main, argv + ["--out", str(cut), "--resume"]) == 0
    assert "resuming at t = 1" in capsys.readouterr().err
    _assert_same_outputs(straight, cut)
    assert not (cut / drillstring.CHECKPOINT_FILE).exists() and not log.exists()


def test_checkpoint_of_the_earlier_format_resumes(tmp_path, monkeypatch):
    """A checkpoint.pkl written before the log went to segments (the whole log inside, as
    write_checkpoint wrote it up to 9f07a93) resumes too, to the straight run's outputs: its
    log becomes segment 0."""
    argv = LUMPED + ["--t-final", "2", "--checkpoint-every", "0.5"]
    straight, old = tmp_path / "straight", tmp_path / "old"
    assert run(drillstring.main, argv + ["--out", str(straight)]) == 0
    _cut_at_checkpoint(monkeypatch, argv + ["--out", str(old)], cut_at=3)
    checkpoint, _ = drillstring.read_checkpoint(old)
    packed = {name: value for name, value in vars(checkpoint).items() if name not in ("first_sample", "first_event")}
    packed["samples"] = {name: np.vstack(rows) if rows else None for name, rows in checkpoint.samples.items()}
    (old / drillstring.CHECKPOINT_FILE).write_bytes(pickle.dumps(packed))
    shutil.rmtree(old / drillstring.CHECKPOINT_LOG_DIR)
    assert run(drillstring.main, argv + ["--out", str(old), "--resume"]) == 0
    _assert_same_outputs(straight, old)
