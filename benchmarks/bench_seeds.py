"""Benchmark: the default cascaded-PID answer does not depend on the seed or on the number of starts.

For seeds 0-19 and ``multistart`` 1, 4, 8 and 16, ``solve(controller="cpid")``
on the default problem, on the implementation model and under ``--ideal``.
Every run must be ``optimal``; the spread of the objective (mean
20 log10 |Z| over the impedance band) over all runs of a model is the figure.
The baseline is the default run (seed 0, multistart 4) of the same model.

Run: ``python benchmarks/bench_seeds.py [--ideal-only] [--json FILE]``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

from bench_tuner import machine

from sea_tune.model.problem import load_problem
from sea_tune.tuning.solve import solve
from sea_tune.tuning.spec import spec_from_problem

SEEDS = range(20)
STARTS = (1, 4, 8, 16)


def sweep(prob: Any) -> dict[str, Any]:
    base = spec_from_problem(prob)
    rows = []
    for n in STARTS:
        for seed in SEEDS:
            t = time.perf_counter()
            res = solve(prob, "cpid", replace(base, seed=seed, multistart=n))
            rows.append({"seed": seed, "multistart": n, "status": str(res.status), "objective": res.objective,
                         "certified": res.solver.get("certified"), "converged": res.solver.get("converged"),
                         "time_s": time.perf_counter() - t})
            print(f"  multistart {n:2d} seed {seed:2d}: {res.status} {res.objective} ({rows[-1]['time_s']:.2f} s)", flush=True)
    objs = [r["objective"] for r in rows if r["status"] == "optimal"]
    default = next(r for r in rows if r["seed"] == 0 and r["multistart"] == 4)
    return {
        "runs": len(rows),
        "optimal": len(objs),
        "spread_db": (max(objs) - min(objs)) if objs else None,
        "default_objective": default["objective"],
        "worst_vs_default_db": (max(objs) - default["objective"]) if objs else None,
        "mean_time_s": sum(r["time_s"] for r in rows) / len(rows),
        "rows": rows,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ideal-only", action="store_true")
    ap.add_argument("--json", default=str(Path(__file__).with_name("bench_seeds.json")))
    args = ap.parse_args(argv)
    prob = load_problem(None)
    out: dict[str, Any] = {"machine": machine()}
    for label, p in (("ideal", prob.ideal()), ("implementation", None if args.ideal_only else prob)):
        if p is None:
            continue
        print(label, flush=True)
        out[label] = sweep(p)
        s = out[label]
        print(f"{label}: {s['optimal']}/{s['runs']} optimal, spread {s['spread_db']:.3g} dB, mean {s['mean_time_s']:.2f} s")
    with open(args.json, "w") as fh:
        json.dump(out, fh, indent=1)
    ok = all(out[k]["optimal"] == out[k]["runs"] and out[k]["spread_db"] <= 0.01 for k in ("ideal", "implementation") if k in out)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
