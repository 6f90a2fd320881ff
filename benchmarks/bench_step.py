"""Benchmark: what the step figures add to ``sea-tune analyze`` (issue 18), before and after in one run.

Each figure is the median of ``--runs`` fresh processes, alternating the two:

* **after**: ``sea-tune analyze --json`` as it is (each of the nine loops'
  step figures included);
* **before**: the same command with the step figures switched off in that
  process (``StepMethods.step_info`` replaced by a constant record), so the
  same code runs but for them.

Also, in one process, the step figures alone: ``step_info()`` of the nine
loops (fresh loops, so nothing is cached), and one ``prove_step`` per loop
for reference (the proof is not part of ``analyze``).

The target: at most 20 % more than before. Run:
``python benchmarks/bench_step.py [--runs 7] [--json FILE]``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

CHILD = """
import sys
from sea_tune.cli.main import main
if sys.argv[1] == "before":
    from sea_tune.analysis import step
    fixed = step.StepInfo.unstable(0.02, 1.0)
    step.StepMethods.step_info = lambda self, settling_band=0.02: fixed
sys.argv = ["sea-tune", "analyze", "--json"]
raise SystemExit(main(["analyze", "--json"]))
"""


def fresh(mode: str) -> float:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", CHILD, mode], check=True, capture_output=True, cwd=ROOT)
    return time.perf_counter() - t0


def in_process() -> dict[str, float]:
    from sea_tune.analysis.step_proof import prove_step
    from sea_tune.design.rules import closed_loop
    from sea_tune.model.controllers import PAPER_CONTROLLERS
    from sea_tune.model.problem import load_problem

    prob = load_problem(None)
    out = {}
    for label, p in (("implementation", prob), ("ideal", prob.ideal())):
        loops = [closed_loop(c, p) for c in PAPER_CONTROLLERS]
        t0 = time.perf_counter()
        infos = [lp.step_info() for lp in loops]
        out[f"step_figures_nine_{label}_s"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        for lp, info in zip(loops, infos):
            prove_step(lp, info.overshoot_pct + 0.01)
        out[f"prove_step_nine_{label}_s"] = time.perf_counter() - t0
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=7)
    ap.add_argument("--json", metavar="FILE")
    args = ap.parse_args()
    fresh("after")  # warm the file cache
    times: dict[str, list[float]] = {"before": [], "after": []}
    for _ in range(args.runs):
        for mode in ("before", "after"):
            times[mode].append(fresh(mode))
    before, after = statistics.median(times["before"]), statistics.median(times["after"])
    res = {"analyze_before_s": before, "analyze_after_s": after, "added_fraction": after / before - 1.0,
           "runs": args.runs, **in_process()}
    for k, x in res.items():
        print(f"{k:<36} {x:.4g}")
    print(f"target: at most +20 %: {'met' if res['added_fraction'] <= 0.2 else 'NOT met'}")
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
