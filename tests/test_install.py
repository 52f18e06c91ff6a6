"""The installed package claims one top-level name (issue 11): a wheel installed beside PyPI's
`diagrams` package (which owns the top-level name `diagrams`) still runs its CLIs, and removing
`diagrams` again removes nothing of ours."""

import os
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def run(*args, cwd, check=True):
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    env["MPLBACKEND"] = "Agg"
    return subprocess.run([str(a) for a in args], cwd=cwd, env=env, check=check, capture_output=True,
                          text=True, timeout=600)


@pytest.mark.slow
def test_wheel_beside_pypi_diagrams_runs_its_cli_and_survives_its_removal(tmp_path):
    pip = [sys.executable, "-m", "pip"]
    run(*pip, "wheel", "--quiet", "--no-deps", "--no-build-isolation", "-w", tmp_path / "dist", ROOT, cwd=tmp_path)
    wheel = next((tmp_path / "dist").glob("downhole_dynamics-*.whl"))
    venv = tmp_path / "venv"
    run(sys.executable, "-m", "venv", "--without-pip", venv, cwd=tmp_path)
    python = venv / "bin" / "python"
    site = Path(run(python, "-c", "import sysconfig; print(sysconfig.get_path('purelib'))", cwd=tmp_path).stdout.strip())
    # the dependencies (drake, numpy, ...) come from the test environment: a path line in a .pth
    # (its own .pth files, such as our editable finder, are not processed from there)
    (site / "dependencies.pth").write_text(sysconfig.get_path("purelib") + "\n")
    run(*pip, "--python", python, "install", "--quiet", "--no-deps", wheel, cwd=tmp_path)
    run(*pip, "--python", python, "install", "--quiet", "--no-deps", "diagrams", cwd=tmp_path)

    where = run(python, "-c", "import importlib.util as u, downhole_dynamics.diagrams as d; "
                "print(d.__file__); print(u.find_spec('diagrams').origin)", cwd=tmp_path).stdout.split()
    assert Path(where[0]).is_relative_to(site / "downhole_dynamics")      # ours, from the wheel
    assert Path(where[1]) == site / "diagrams" / "__init__.py"             # PyPI's keeps its name
    for top in ("systems", "analysis"):
        assert not (site / top).exists()

    def rotor_stator_cli(out):
        result = run(venv / "bin" / "downhole-rotor-stator", "--mu", "0.15", "--t-final", "0.02", "--no-plots", "--out", out,
                     cwd=tmp_path, check=False)
        assert result.returncode == 0, result.stderr
        assert (out / "timeseries.csv").stat().st_size > 0

    rotor_stator_cli(tmp_path / "out1")
    bad = run(python, "-m", "downhole_dynamics", "rotor-stator", "--mu", "-1", "--out", tmp_path / "out2",
              cwd=tmp_path, check=False)
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1
    run(*pip, "--python", python, "uninstall", "--quiet", "--yes", "diagrams", cwd=tmp_path)
    assert (site / "downhole_dynamics" / "diagrams" / "__init__.py").exists()
    rotor_stator_cli(tmp_path / "out3")


def test_every_cli_module_with_a_main_has_a_subcommand():
    from downhole_dynamics.cli import COMMANDS

    with_main = {p.stem for p in (ROOT / "analysis").glob("*.py")
                 if not p.stem.startswith("_") and "\ndef main(" in p.read_text()}
    assert with_main == {module for module, _ in COMMANDS.values()}
    scripts = (ROOT / "pyproject.toml").read_text()
    for command in COMMANDS:
        assert f'downhole-{command} = "downhole_dynamics.cli:{command.replace("-", "_")}"' in scripts


def test_unknown_subcommand_is_one_line_and_exit_2(capsys):
    from downhole_dynamics.cli import main

    assert main(["no-such-thing"]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
