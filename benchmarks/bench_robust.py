"""Benchmark: the robust default solve against today's nominal one (issue 16: at most 2x), in one run.

Named baseline: ``--before REV`` (default ``23260c3``, main before the robust default), whose
``sea-tune solve --controller cpid`` is the nominal design (its delay and one more sample). It is
built and installed like the working tree (``pip install --no-deps --target``); the runs alternate
(before, after, after with ``--robustness 0``, ...), so that the machine's load falls on all three.
Each figure is the median of ``--runs`` whole processes, wall time and CPU time (user + system: the
steadier figure on a shared machine).

The price of robustness is recorded beside: the objective of the robust design against the nominal
one (dB), and the nominal answer of the working tree against the baseline's (it must agree to 1e-6 dB).

Run: ``python benchmarks/bench_robust.py [--before 23260c3] [--runs 3] [--json benchmarks/bench_robust.json]``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
from bench_speed import timed  # noqa: E402
from bench_startup import install  # noqa: E402

SOLVE = ["-m", "sea_tune.cli", "solve", "--controller", "cpid", "--json"]
#: name -> (which install, argv)
CASES = {
    "nominal_before": ("before", SOLVE),
    "robust_after": ("after", SOLVE),
    "nominal_after": ("after", [*SOLVE, "--robustness", "0"]),
}
TARGET = 2.0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--before", default="23260c3", metavar="REV")
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--json", metavar="FILE")
    args = ap.parse_args()
    from bench_tuner import machine

    walls: dict[str, list[float]] = {n: [] for n in CASES}
    cpus: dict[str, list[float]] = {n: [] for n in CASES}
    outs: dict[str, dict[str, Any]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        wt = Path(tmp) / "before-tree"
        subprocess.run(["git", "worktree", "add", "--detach", str(wt), args.before], cwd=ROOT, check=True, capture_output=True)
        try:
            where = {"before": install(wt, Path(tmp) / "before"), "after": install(ROOT, Path(tmp) / "after")}
            with tempfile.TemporaryDirectory() as cwd:
                for _ in range(args.runs):
                    for n, (k, argv) in CASES.items():
                        w, cpu, out = timed(argv, where[k], cwd)
                        walls[n].append(w)
                        cpus[n].append(cpu)
                        outs[n] = json.loads(out)
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(wt)], cwd=ROOT, check=False, capture_output=True)
    med = {n: statistics.median(v) for n, v in walls.items()}
    cpu = {n: statistics.median(v) for n, v in cpus.items()}
    ratio = med["robust_after"] / med["nominal_before"]
    obj = {n: outs[n]["objective"] for n in CASES}
    res = {
        "machine": machine(), "before": args.before, "runs": args.runs, "load_average": os.getloadavg(),
        "wall_s": med, "cpu_s": cpu, "cpu_ratio": cpu["robust_after"] / cpu["nominal_before"], "status": {n: outs[n]["status"] for n in CASES}, "objective_db": obj,
        "robust_over_nominal_before": ratio, "target": TARGET, "met": ratio <= TARGET,
        "robust_over_nominal_after": med["robust_after"] / med["nominal_after"],
        "price_of_robustness_db": obj["robust_after"] - obj["nominal_after"],
        "nominal_unchanged_db": obj["nominal_after"] - obj["nominal_before"],
        "scenarios": {"robust": len(outs["robust_after"]["scenarios"]), "nominal": len(outs["nominal_after"]["scenarios"])},
        "scenario_rounds": outs["robust_after"]["solver"].get("scenario_rounds"),
    }
    for n in CASES:
        print(f"{n:15s} {med[n]:7.3f} s wall, {cpu[n]:7.3f} s CPU  {outs[n]['status']:10s} objective {obj[n]:.9f} dB")
    print(f"robust / nominal (before): {ratio:.3f} (target <= {TARGET:g}: {'met' if res['met'] else 'NOT met'}); "
          f"price of robustness {res['price_of_robustness_db']:+.4f} dB; nominal unchanged to {abs(res['nominal_unchanged_db']):.2g} dB")
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=1) + "\n")
    return 0 if res["met"] and abs(res["nominal_unchanged_db"]) <= 1e-6 else 1


if __name__ == "__main__":
    raise SystemExit(main())
