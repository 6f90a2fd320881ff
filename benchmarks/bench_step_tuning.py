"""Benchmark: what an overshoot bound costs a cascaded-PID solve (issue 18), with and without it in one run.

Each figure is the median of ``--runs`` fresh processes, alternating the two:

* **without**: ``sea-tune solve --controller cpid --json`` (the default, robust solve);
* **with**: the same with ``--overshoot-pct P`` (default 5, issue 18's figure: the reference overshoots
  30.3 % and the default design 18.9 %, so the bound binds).

The figures compared are the result's own ``solve_time_s`` (the tuner, without the process start-up) and the
process's CPU time (user + system, from ``resource.getrusage``: on a machine shared with other jobs the wall
time follows their load, the CPU time much less). The target: at most 2x. Run:
``python benchmarks/bench_step_tuning.py [--runs 3] [--overshoot-pct 5] [--json FILE]``.
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _cpu_children() -> float:
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def _one(extra: list[str]) -> tuple[float, float, str, float | None, float]:
    """``(solve_time_s, wall_s, status, proved overshoot, cpu_s)`` of one fresh ``sea-tune solve``."""
    t0, c0 = time.perf_counter(), _cpu_children()
    r = subprocess.run([sys.executable, "-m", "sea_tune.cli", "solve", "--controller", "cpid", *extra, "--json"],
                       capture_output=True, text=True, cwd=ROOT, timeout=1800)
    wall, cpu = time.perf_counter() - t0, _cpu_children() - c0
    d = json.loads(r.stdout)
    proof = next((c.get("step_proof") for c in d.get("checks", []) if c["name"] == "overshoot"), None)
    return float(d["solve_time_s"]), wall, d["status"], None if proof is None else proof["overshoot_upper_pct"], cpu


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--overshoot-pct", type=float, default=5.0)
    ap.add_argument("--json", metavar="FILE")
    args = ap.parse_args()
    rows: dict[str, list[tuple[float, float, str, float | None, float]]] = {"without": [], "with": []}
    for _ in range(args.runs):  # alternating, so that the machine's load falls on both alike
        rows["without"].append(_one([]))
        rows["with"].append(_one(["--overshoot-pct", repr(args.overshoot_pct)]))
    out = {}
    for k, rs in rows.items():
        out[k] = {"solve_s": statistics.median(r[0] for r in rs), "wall_s": statistics.median(r[1] for r in rs),
                  "cpu_s": statistics.median(r[4] for r in rs),
                  "status": sorted({r[2] for r in rs}), "overshoot_upper_pct": rs[-1][3], "runs": [list(r) for r in rs]}
    out["ratio"] = out["with"]["solve_s"] / out["without"]["solve_s"]
    out["cpu_ratio"] = out["with"]["cpu_s"] / out["without"]["cpu_s"]
    out["overshoot_pct"] = args.overshoot_pct
    out["target_met"] = out["ratio"] <= 2.0 and out["cpu_ratio"] <= 2.0
    text = json.dumps(out, indent=1)
    print(text)
    if args.json:
        Path(args.json).write_text(text + "\n")


if __name__ == "__main__":
    main()
