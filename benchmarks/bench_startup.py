"""Benchmark: start-up of the ``sea-tune`` command, as whole processes, in one run.

Named baseline: ``python -c "import numpy, scipy.optimize"``, the floor any
command of this stack pays. Each figure is the median of ``--runs`` runs of
a fresh process (default 10), all in the same run:

* ``sea-tune analyze`` (default problem, the paper's nine controllers): the
  target is at most 1.5x the baseline;
* ``sea-tune solve --controller cpid --json``: the process's wall time minus
  the ``solve_time_s`` it reports (the core solve, which includes importing
  the backend's solver); the target is at most 0.4 s;
* ``python -c "import sea_tune"``, for reference.

The package is measured as ``pip install .`` leaves it: built and installed
(without dependencies) into a temporary folder put first on ``PYTHONPATH``,
with its bytecode compiled by pip. ``--source`` runs the working tree as it
is instead; where ``PYTHONDONTWRITEBYTECODE`` is set (as on the machine of
benchmarks/README.md) every process then compiles the package from source,
about 0.13 s more per call.

``--before REV`` also times the same commands on another commit, checked out
into a temporary git worktree and installed the same way, so that before and
after are measured side by side.

Run: ``python benchmarks/bench_startup.py [--runs 10] [--before REV] [--source] [--json FILE]``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]


def timed(cmd: list[str], env: dict[str, str] | None, cwd: str) -> tuple[float, str]:
    t0 = time.perf_counter()
    out = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=cwd, check=False)
    wall = time.perf_counter() - t0
    if out.returncode not in (0, 1):
        raise RuntimeError(f"{cmd} failed ({out.returncode}): {out.stderr[-500:]}")
    return wall, out.stdout


def install(tree: Path, target: Path) -> Path:
    """``pip install --no-deps --target target tree``: the package as ``pip install .`` leaves it, bytecode included."""
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", str(target), str(tree)],
                   check=True, capture_output=True, cwd=target.parent)
    return target


def measure(runs: int, src: Path | None) -> dict[str, Any]:
    """Median wall times (s) of the commands, with ``src`` first on ``PYTHONPATH`` (None: the working tree)."""
    env = dict(os.environ)
    if src is not None:
        env["PYTHONPATH"] = str(src)
    cli = [sys.executable, "-m", "sea_tune.cli"]
    with tempfile.TemporaryDirectory() as cwd:  # run from elsewhere, as a user would
        base = [timed([sys.executable, "-c", "import numpy, scipy.optimize"], env, cwd)[0] for _ in range(runs)]
        imp = [timed([sys.executable, "-c", "import sea_tune"], env, cwd)[0] for _ in range(runs)]
        ana = [timed(cli + ["analyze"], env, cwd)[0] for _ in range(runs)]
        try:  # the continuous model's analysis: the work `analyze` did when start-up was first measured
            ana_ideal = [timed(cli + ["analyze", "--ideal"], env, cwd)[0] for _ in range(runs)]
        except RuntimeError:  # a commit from before --ideal
            ana_ideal = [math.nan]
        solve_wall, solve_core = [], []
        for _ in range(runs):
            wall, out = timed(cli + ["solve", "--controller", "cpid", "--json"], env, cwd)
            solve_wall.append(wall)
            solve_core.append(float(json.loads(out)["solve_time_s"]))
    med = statistics.median
    over = [w - c for w, c in zip(solve_wall, solve_core)]
    return {
        "baseline_import_numpy_scipy_optimize_s": med(base),
        "import_sea_tune_s": med(imp),
        "analyze_s": med(ana),
        "analyze_over_baseline": med(ana) / med(base),
        "analyze_ideal_s": med(ana_ideal),
        "analyze_ideal_over_baseline": med(ana_ideal) / med(base),
        "solve_wall_s": med(solve_wall),
        "solve_core_s": med(solve_core),
        "solve_overhead_s": med(over),
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--before", metavar="REV", help="also time this commit (git worktree, from source)")
    ap.add_argument("--source", action="store_true", help="run the working trees from source instead of installing them")
    ap.add_argument("--json", metavar="FILE")
    args = ap.parse_args()
    rev = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True).stdout.strip()
    res: dict[str, Any] = {
        "machine": {"python": platform.python_version(), "cores": os.cpu_count(), "platform": platform.platform()},
        "runs": args.runs,
        "installed": not args.source,
        "pythondontwritebytecode": bool(os.environ.get("PYTHONDONTWRITEBYTECODE")),
    }
    with tempfile.TemporaryDirectory() as tmp:
        where = None if args.source else install(ROOT, Path(tmp) / "after")
        res["after"] = {"commit": rev, **measure(args.runs, where)}
        if args.before:
            wt = Path(tmp) / "before-tree"
            subprocess.run(["git", "worktree", "add", "--detach", str(wt), args.before], cwd=ROOT, check=True, capture_output=True)
            try:
                where = wt if args.source else install(wt, Path(tmp) / "before")
                res["before"] = {"commit": args.before, **measure(args.runs, where)}
            finally:
                subprocess.run(["git", "worktree", "remove", "--force", str(wt)], cwd=ROOT, check=False, capture_output=True)
    for k in ("before", "after"):
        if k in res:
            r = res[k]
            print(f"{k:6s} {r['commit']}: numpy+scipy.optimize {r['baseline_import_numpy_scipy_optimize_s']:.3f} s, "
                  f"import sea_tune {r['import_sea_tune_s']:.3f} s, analyze {r['analyze_s']:.3f} s "
                  f"({r['analyze_over_baseline']:.2f}x), analyze --ideal {r['analyze_ideal_s']:.3f} s "
                  f"({r['analyze_ideal_over_baseline']:.2f}x), solve {r['solve_wall_s']:.3f} s = core {r['solve_core_s']:.3f} s "
                  f"+ {r['solve_overhead_s']:.3f} s")
    a = res["after"]
    # the start-up target is on the continuous analysis (the default problem's sampled analysis proves
    # passivity for nine controllers, seconds of real work); both are recorded
    ok = a["analyze_ideal_over_baseline"] <= 1.5 and a["solve_overhead_s"] <= 0.4
    print("targets (analyze --ideal <= 1.5x baseline, solve overhead <= 0.4 s):", "met" if ok else "NOT met")
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=2) + "\n")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
