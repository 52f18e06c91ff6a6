"""Regenerate docs/gallery/*.png with the project's own CLIs (``make gallery``; ~15 min on 2 cores).

The gallery of the docs site shows the thesis figures the project reproduces.
The PNGs are committed (each < 300 kB) so that ``make docs`` builds in
seconds from a fresh clone; this script is how they were made, and each
entry of :data:`GALLERY` names the command line that draws its figure.
Run it after a change to a model or a figure and commit the PNGs.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
GALLERY_DIR = Path(__file__).resolve().parent / "gallery"

# (name of the run, CLI arguments after "python", {file the CLI writes: name in docs/gallery})
RUNS = [
    ("campbell", ["analysis/campbell.py", "--out", "{out}"], {"campbell.png": "campbell.png"}),
    ("rotor_stator", ["analysis/rotor_stator.py", "--mu", "0.15", "--out", "{out}"],
     {"panels.png": "rotor_stator_mu015_panels.png"}),
    ("rotor_stator_thesis", ["analysis/rotor_stator.py", "--mu", "0.15", "--thesis-torque-sign", "--accuracy", "1e-9",
                             "--out", "{out}"],
     {"panel_d_whirl_speed.png": "rotor_stator_thesis_sign_whirl.png",
      "panel_c_spin_speed.png": "rotor_stator_thesis_sign_spin.png"}),
    ("differential_sticking", ["analysis/differential_sticking.py", "--out", "{out}"],
     {"fig11_sticking_uncoated.png": "fig11_sticking_uncoated.png",
      "fig14_sticking_steel_centralizer.png": "fig14_sticking_steel_centralizer.png",
      "fig15_sticking_teflon_centralizer.png": "fig15_sticking_teflon_centralizer.png"}),
    ("soft_string", ["analysis/soft_string.py", "--thesis", "--out", "{out}"],
     {"planner.png": "soft_string_thesis.png"}),
    ("wireline_quick", ["analysis/wireline_study.py", "--quick", "--no-table1", "--out", "{out}"],
     {"fig9.png": "wireline_fig9_quick.png", "fig17.png": "wireline_fig17_quick.png",
      "fig20.png": "wireline_fig20_quick.png", "fig27.png": "wireline_fig27_quick.png"}),
]
MAX_BYTES = 300_000


def main(argv=None) -> int:
    only = set(argv if argv is not None else sys.argv[1:])
    GALLERY_DIR.mkdir(exist_ok=True)
    for name, args, files in RUNS:
        if only and name not in only:
            continue
        with tempfile.TemporaryDirectory() as out:
            command = [sys.executable] + [a.format(out=out) for a in args]
            print("$", " ".join(command[1:]), flush=True)
            subprocess.run(command, cwd=ROOT, check=True)
            for source, target in files.items():
                written = Path(out) / source
                if written.stat().st_size > MAX_BYTES:
                    raise SystemExit(f"{source}: {written.stat().st_size} bytes, over the gallery's {MAX_BYTES}")
                shutil.copyfile(written, GALLERY_DIR / target)
                print(f"  -> docs/gallery/{target}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
