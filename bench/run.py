"""Run the benchmarks and write bench/results.json.

Each ``bench/bench_<name>.py`` defines ``run() -> dict`` returning the
measured figures (wall times in seconds, counts) together with the baseline
measured in the same run. This runner imports them one by one, times nothing
itself, and writes one JSON document with the machine description.

    python bench/run.py [--only NAME[,NAME]] [--out bench/results.json]

A benchmark that fails is reported in the JSON (``error``) and makes the
runner exit 1 after the others ran.
"""

from __future__ import annotations

import argparse
import datetime
import importlib.util
import json
import os
import platform
import sys
import traceback
from pathlib import Path

HERE = Path(__file__).resolve().parent


def machine() -> dict:
    import numpy
    import scipy
    info = {
        "python": platform.python_version(),
        "platform": platform.platform(),
        "cpu_count": os.cpu_count(),
        "numpy": numpy.__version__,
        "scipy": scipy.__version__,
        "date": datetime.datetime.now().isoformat(timespec="seconds"),
    }
    try:
        import pydrake
        info["drake"] = getattr(pydrake, "__version__", "unknown")
    except ImportError:  # pragma: no cover
        pass
    try:
        with open("/proc/cpuinfo") as handle:
            for line in handle:
                if line.startswith("model name"):
                    info["cpu"] = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return info


def load(path: Path):
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", default="", help="comma-separated benchmark names (bench_<name>.py)")
    parser.add_argument("--out", default=str(HERE / "results.json"))
    args = parser.parse_args(argv)
    wanted = {name for name in args.only.split(",") if name}
    sys.path.insert(0, str(HERE))
    out_path = Path(args.out)
    results = {}
    if wanted and out_path.exists():  # keep earlier figures of benchmarks not re-run
        results = json.loads(out_path.read_text()).get("benchmarks", {})
    failed = False
    for path in sorted(HERE.glob("bench_*.py")):
        name = path.stem[len("bench_"):]
        if wanted and name not in wanted:
            continue
        print(f"[bench] {name} ...", flush=True)
        try:
            results[name] = load(path).run()
        except Exception:  # report and continue with the others
            failed = True
            results[name] = {"error": traceback.format_exc()}
            print(results[name]["error"], file=sys.stderr)
        print(json.dumps(results[name], indent=2, default=float), flush=True)
    document = {"machine": machine(), "benchmarks": results}
    out_path.write_text(json.dumps(document, indent=2, default=float) + "\n")
    print(f"[bench] wrote {out_path}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
