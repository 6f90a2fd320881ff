"""Benchmark: the speed targets of issue 15, against a named baseline commit, in one run.

Named baseline: ``--before REV`` (default ``df10cc1``, main when the targets were set), built and
installed like the working tree (``pip install --no-deps --target``, bytecode compiled), each put
first on ``PYTHONPATH`` of a fresh process. The runs of the two alternate (before, after, before,
...), so that a drift of the machine's load falls on both. Each figure is the median of ``--runs``.

Cases and targets (after / before):

- ``sea-tune solve --controller cpid``: <= 1/3. The working tree runs it with ``--robustness 0``, the
  nominal spec that was df10cc1's default;
- ``sea-tune solve --controller cpid --ideal``: <= 1/3;
- the 20-point ideal cpid front (``noise_rms``), serial: <= 1/2; and the same with the forked starts
  off (``SEA_TUNE_FORK=0``: one core);
- ``sea-tune analyze``: <= 1/2;
- ``sea-tune analyze --ideal``: <= 1.5x ``import numpy, scipy.optimize``;
- the robust default solve (issue 16's robustness 0.1): <= 2x df10cc1's nominal solve.

Every figure is a whole process's wall time (the targets' measure), with its CPU time (user + system)
beside it, steadier on a shared machine; the solves' ``solve_time_s`` (the core ``solve()`` call) too.
The answers are compared too: a speed-up that changes an objective by more than 1e-9 dB, or a
certified status, is reported as such.

Run: ``python benchmarks/bench_speed.py [--before df10cc1] [--runs 3] [--json benchmarks/bench_speed.json]``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
from bench_startup import install  # noqa: E402

FRONT = ("import json, sea_tune as st; fr = st.front(st.default_problem().ideal(), ['cpid'], 'noise_rms', "
         "'impedance_db', 20); c = fr['cpid']; print(json.dumps({'certified': sum(p.certified for p in c.points), "
         "'y': [p.y for p in c.points]}))")

#: name -> (argv after the interpreter, the target ratio or None, how the figure is judged)
CASES: dict[str, list[str]] = {
    "baseline_import": ["-c", "import numpy, scipy.optimize"],
    "solve_cpid": ["-m", "sea_tune.cli", "solve", "--controller", "cpid", "--json"],
    "solve_cpid_ideal": ["-m", "sea_tune.cli", "solve", "--controller", "cpid", "--ideal", "--json"],
    "analyze": ["-m", "sea_tune.cli", "analyze", "--json"],
    "analyze_ideal": ["-m", "sea_tune.cli", "analyze", "--ideal"],
    "front_cpid_ideal_20": ["-c", FRONT],
}
#: the working tree's own command where it differs: issue 15's solve target is the nominal spec (df10cc1's
#: default); the robust default (robustness 0.1 since issue 16) has its own budget, 2x that nominal solve
AFTER: dict[str, list[str]] = {"solve_cpid": [*CASES["solve_cpid"], "--robustness", "0"]}
CASES["solve_cpid_robust"] = CASES["solve_cpid"]  # the default command on both trees
#: the working tree on one core: its forked starts off (``SEA_TUNE_FORK=0``), the "serial" of the front's target
CASES["front_cpid_ideal_20_one_core"] = CASES["front_cpid_ideal_20"]
ENV_AFTER: dict[str, dict[str, str]] = {"front_cpid_ideal_20_one_core": {"SEA_TUNE_FORK": "0"}}
TARGETS = {"solve_cpid": 1 / 3, "solve_cpid_ideal": 1 / 3, "front_cpid_ideal_20": 1 / 2, "front_cpid_ideal_20_one_core": 1 / 2,
           "analyze": 1 / 2, "solve_cpid_robust": 2.0}


def timed(args: list[str], src: Path, cwd: str, env_extra: dict[str, str] | None = None) -> tuple[float, float, str]:
    """Wall time and CPU time (user + system, s) of one process, and its stdout.

    The CPU time is the steadier figure on a shared machine: other jobs lengthen the wall time of both trees.
    """
    env = dict(os.environ, PYTHONPATH=str(src), **(env_extra or {}))
    c0, t0 = os.times(), time.perf_counter()
    out = subprocess.run([sys.executable, *args], capture_output=True, text=True, env=env, cwd=cwd, check=False)
    wall, c1 = time.perf_counter() - t0, os.times()
    if out.returncode not in (0, 1):
        raise RuntimeError(f"{args} failed ({out.returncode}): {out.stderr[-800:]}")
    return wall, (c1.children_user - c0.children_user) + (c1.children_system - c0.children_system), out.stdout


def answer(name: str, stdout: str) -> dict[str, Any] | None:
    """What must not change: status and objective of a solve, certified count and objectives of a front."""
    if name.startswith("solve"):
        d = json.loads(stdout)
        return {"status": d["status"], "objective": d["objective"], "core_s": d["solve_time_s"]}
    if name.startswith("front"):
        return json.loads(stdout)
    return None


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--before", default="df10cc1", metavar="REV")
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--only", nargs="*", choices=list(CASES), help="time these cases only")
    ap.add_argument("--json", metavar="FILE")
    args = ap.parse_args()
    from bench_tuner import machine

    rev = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True).stdout.strip()
    dirty = bool(subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=ROOT,
                                capture_output=True, text=True).stdout.strip())
    names = args.only or list(CASES)
    load0 = os.getloadavg()
    walls: dict[str, dict[str, list[float]]] = {k: {n: [] for n in names} for k in ("before", "after")}
    cpus: dict[str, dict[str, list[float]]] = {k: {n: [] for n in names} for k in ("before", "after")}
    answers: dict[str, dict[str, Any]] = {"before": {}, "after": {}}
    with tempfile.TemporaryDirectory() as tmp:
        wt = Path(tmp) / "before-tree"
        subprocess.run(["git", "worktree", "add", "--detach", str(wt), args.before], cwd=ROOT, check=True, capture_output=True)
        try:
            where = {"before": install(wt, Path(tmp) / "before"), "after": install(ROOT, Path(tmp) / "after")}
            with tempfile.TemporaryDirectory() as cwd:  # run from elsewhere, as a user would
                for _ in range(args.runs):
                    for n in names:
                        for k in ("before", "after"):
                            argv = AFTER.get(n, CASES[n]) if k == "after" else CASES[n]
                            w, cpu, out = timed(argv, where[k], cwd, ENV_AFTER.get(n) if k == "after" else None)
                            walls[k][n].append(w)
                            cpus[k][n].append(cpu)
                            a = answer(n, out)
                            if a is not None:
                                answers[k].setdefault(n, []).append(a)
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(wt)], cwd=ROOT, check=False, capture_output=True)
    med = {k: {n: statistics.median(v) for n, v in walls[k].items()} for k in walls}
    rows, ok = [], True
    for n in names:
        b, a = med["before"][n], med["after"][n]
        cb, ca = (statistics.median(cpus[k][n]) for k in ("before", "after"))
        row: dict[str, Any] = {"case": n, "before_s": b, "after_s": a, "ratio": a / b,
                               "cpu_before_s": cb, "cpu_after_s": ca, "cpu_ratio": ca / cb}
        if n in TARGETS:
            row["target"] = TARGETS[n]
            row["met"] = a / b <= TARGETS[n]
        if n == "analyze_ideal" and "baseline_import" in med["after"]:
            row["over_baseline_after"] = a / med["after"]["baseline_import"]
            row["over_baseline_before"] = b / med["before"]["baseline_import"]
            row["target"] = 1.5
            row["met"] = row["over_baseline_after"] <= 1.5
        if n in answers["after"] and n != "solve_cpid_robust":  # that one is another problem: the robust design
            ab, aa = answers["before"][n][0], answers["after"][n][0]
            if n.startswith("solve"):
                row["core_before_s"] = statistics.median(x["core_s"] for x in answers["before"][n])
                row["core_after_s"] = statistics.median(x["core_s"] for x in answers["after"][n])
                row["same_answer"] = ab["status"] == aa["status"] and abs(ab["objective"] - aa["objective"]) <= 1e-9
                row["objective_change_db"] = aa["objective"] - ab["objective"]
            else:
                row["same_answer"] = ab["certified"] == aa["certified"] and all(
                    y1 is not None and y0 is not None and y1 <= y0 + 1e-6 for y0, y1 in zip(ab["y"], aa["y"]))
                row["certified"] = [ab["certified"], aa["certified"]]
        ok &= row.get("met", True) and row.get("same_answer", True)
        rows.append(row)
        extra = f", target {row['target']:.3g}: {'met' if row['met'] else 'NOT met'}" if "target" in row else ""
        print(f"{n:22s} before {b:7.3f} s  after {a:7.3f} s  ratio {a / b:5.3f} (CPU {ca / cb:5.3f}){extra}"
              + (f"  same answer: {row['same_answer']}" if "same_answer" in row else ""))
    res = {"machine": machine(), "before": args.before, "after": rev + ("+dirty" if dirty else ""), "runs": args.runs,
           "load_average_start": load0, "load_average": os.getloadavg(), "rows": rows}
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=2) + "\n")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
