"""Benchmark: a 20-point noise_rms / impedance_db front of the cascaded PID, ideal model, in one run.

Three ways, on the same problem (the default, ``--ideal``), the same spec and the same 20 bounds:

* **baseline, a script of cold solves**: ``sea_tune.solve`` once per bound of
  the front, each from the reference design (what one writes without a front
  API), serially;
* **front, serial**: ``sea_tune.front(...)`` on the default serial executor
  (anchors, warm-started chains, repairs);
* **front, 2 workers**: the same on a process pool of two (``--workers 2``);
  the pool is started inside the timed region, as the CLI does.

Reported: wall time of each, the ratios (front serial over baseline, serial
over 2 workers), and the quality of each set of 20 answers: certified,
non-dominated, and the mean impedance over the points. ``--acceptance`` also
computes the 20-point fronts of cpid, pd-dob and fsft-af on the
implementation model and on the ideal one (2 workers) and checks the issue's
acceptance figures (certified, non-dominated, the paper's analytic pd-dob and
fsft-af on or behind their fronts); they take too long for the test suite.

Run: ``python benchmarks/bench_fronts.py [--json FILE] [--acceptance]``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from typing import Any

import bench_tuner  # its machine() record, shared by the benchmarks

import sea_tune as st
from sea_tune.fronts.executors import make_executor
from sea_tune.tuning.spec import TuneSpec

POINTS = 20


def machine() -> dict[str, Any]:
    return {**bench_tuner.machine(), "load_average_at_start": os.getloadavg()}


def quality(ys: list[float | None], front: Any | None = None) -> dict[str, Any]:
    ok = [y for y in ys if y is not None]
    out = {"certified": len(ok), "mean_impedance_db": sum(ok) / len(ok) if ok else None}
    if front is not None:
        out["nondominated"] = len(front.nondominated())
    return out


def timed_front(workers: int | None, problem: Any) -> tuple[float, Any]:
    t0 = time.perf_counter()
    with make_executor(workers) as ex:
        fr = st.front(problem, ["cpid"], points=POINTS, executor=ex)
    return time.perf_counter() - t0, fr


def acceptance(models: tuple[str, ...] = ("ideal", "implementation")) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for model in models:
        prob = st.default_problem()
        prob = prob.ideal() if model == "ideal" else prob
        t0 = time.perf_counter()
        with make_executor(2) as ex:
            fr = st.front(prob, ["cpid", "pd-dob", "fsft-af"], points=POINTS, executor=ex)
        wall = time.perf_counter() - t0
        res: dict[str, Any] = {"wall_s_2_workers": wall}
        for c in fr.curves:
            pts = c.points
            r = {"certified": sum(p.certified for p in pts), "nondominated": len(c.nondominated()),
                 "x_range": [min((p.x for p in pts if p.certified), default=None), max((p.x for p in pts if p.certified), default=None)],
                 "y_range": [min((p.y for p in pts if p.certified), default=None), max((p.y for p in pts if p.certified), default=None)]}
            for ref in c.references:
                ax, ay = ref.metrics["noise_rms"], ref.metrics["impedance_db"]
                behind = any(p.x <= ax * (1 + 1e-6) and p.y <= ay + 1e-6 for p in c.nondominated())
                r[ref.label] = {"noise_rms": ax, "impedance_db": ay, "passive": ref.passive, "on_or_behind": behind}
            res[c.controller] = r
        fr.write(f"front_{model}.json")  # in the working folder: a few MB, not committed
        out[model] = res
        print(model, json.dumps(res, indent=1), flush=True)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", metavar="FILE")
    ap.add_argument("--acceptance", action="store_true")
    args = ap.parse_args(argv)
    prob = st.default_problem().ideal()
    out: dict[str, Any] = {"machine": machine(), "points": POINTS}

    t_ser, fr = timed_front(None, prob)
    out["front_serial"] = {"wall_s": t_ser, **quality([p.y if p.certified else None for p in fr["cpid"].points], fr)}
    print(f"front, serial:     {t_ser:7.1f} s  {out['front_serial']}", flush=True)
    t_par, fr2 = timed_front(2, prob)
    same = fr2.to_dict(wall_times=False) == fr.to_dict(wall_times=False)
    out["front_2_workers"] = {"wall_s": t_par, "identical_to_serial": same, **quality([p.y if p.certified else None for p in fr2["cpid"].points], fr2)}
    print(f"front, 2 workers:  {t_par:7.1f} s  {out['front_2_workers']}", flush=True)

    # the baseline: one cold solve per bound of the front, serially
    t0 = time.perf_counter()
    ys = []
    for p in fr["cpid"].points:
        spec = TuneSpec.from_table({k: v for k, v in p.result.spec.items()})
        r = st.solve(prob, "cpid", TuneSpec.from_table({**spec.to_dict(), "seed": 0}))
        ys.append(r.objective_parts["impedance_db"] if r.success else None)
    t_base = time.perf_counter() - t0
    diffs = [y - p.y for y, p in zip(ys, fr["cpid"].points) if y is not None and p.certified]
    out["baseline_cold_solves"] = {"wall_s": t_base, **quality(ys), "beats_front_by_over_0.05_db": sum(d < -0.05 for d in diffs),
                                   "best_gain_over_front_db": -min(diffs) if diffs else None}
    print(f"baseline, {POINTS} cold solves: {t_base:7.1f} s  {out['baseline_cold_solves']}", flush=True)
    out["ratios"] = {"front_serial_over_baseline": t_ser / t_base, "serial_over_2_workers": t_ser / t_par}
    print(f"ratios: {out['ratios']}")
    if args.acceptance:
        out["acceptance"] = acceptance()
    out["machine"]["load_average_at_end"] = os.getloadavg()
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=1)
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
