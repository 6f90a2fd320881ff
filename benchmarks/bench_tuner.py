"""Benchmark: ``sea-tune solve --controller cpid`` against a naive formulation, in one run.

The baseline is the formulation a newcomer writes first, on the same default
problem, the same constraint set and the same objective:

* decision variables are the raw gains (no log-space, no scaling);
* every constraint is the raw polynomial inequality ``a(x) - c b(x) >= 0`` in
  ``x = w^2`` with w in rad/s (coefficients spanning ~30 orders of magnitude);
* one fixed grid (200 log-spaced points, 0.01 Hz to 1 kHz), no exact check, no cuts;
* no stability constraint; IPOPT with its default options from the same
  starting gains (the problem's Table 2 reference), capped at ``--cap`` seconds.

Both answers are then judged by sea_tune's exact checks, so "objective" is only
compared between answers that actually meet the spec.

Run: ``python benchmarks/bench_tuner.py [--repeat 5] [--cap 180] [--json FILE]``.
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import subprocess
import sys
import time
from typing import Any

import casadi as ca
import numpy as np

import sea_tune
from sea_tune.exact.poly import peval
from sea_tune.model.controllers import closed_loop_polys
from sea_tune.tuning.constraints import x_polys
from sea_tune.tuning.formulation import gains_at, objective_value, resolve
from sea_tune.tuning.solve import solve
from sea_tune.tuning.spec import TuneSpec
from sea_tune.tuning.verify import check_all


def machine() -> dict[str, Any]:
    cpu = "unknown"
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import os

    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "casadi": ca.__version__,
        "numpy": np.__version__,
        "sea_tune": sea_tune.__version__,
    }


def naive(cap_s: float) -> dict[str, Any]:
    """The newcomer's formulation: raw gains, raw polynomials, fixed grid, default IPOPT."""
    prob = sea_tune.default_problem()
    ctrl = sea_tune.get_controller("cpid")
    r = resolve(prob, ctrl, TuneSpec())
    names = list(r.free)
    k = ca.SX.sym("k", len(names))
    flat = dict(r.fixed)
    flat.update({n: k[i] for i, n in enumerate(names)})
    cl = closed_loop_polys(ctrl.law(prob.plant, ctrl.nest(flat)), prob.plant.inertia, prob.plant.damping, prob.plant.stiffness)
    xp = x_polys(cl, ctrl.sensors)
    grid_hz = np.logspace(-2, 3, 200)
    g, lbg, ubg = [], [], []
    for con in r.constraints:
        a, b = con.polys(xp, as_float=True)
        hz = np.array([con.lo_hz]) if con.point else grid_hz[(grid_hz >= con.lo_hz) & (grid_hz <= con.hi_hz)]
        x = ca.DM((2 * math.pi * hz) ** 2)
        e = peval(a, x) - con.c * peval(b, x)
        g.append(e)
        if con.name == "bandwidth_eq":
            lbg += [0.0] * hz.size
            ubg += [0.0] * hz.size
        elif con.sense == ">=":
            lbg += [0.0] * hz.size
            ubg += [ca.inf] * hz.size
        else:
            lbg += [-ca.inf] * hz.size
            ubg += [0.0] * hz.size
    xo = ca.DM((2 * math.pi * r.objective_hz) ** 2)
    f = ca.sum1(10 * ca.log10(peval(xp["zn2"], xo) / peval(xp["zd2"], xo))) / r.objective_hz.size
    solver = ca.nlpsol("naive", "ipopt", {"x": k, "f": f, "g": ca.vertcat(*g)},
                       {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "ipopt.max_wall_time": cap_s})
    x0 = [r.start[n] for n in names]
    t0 = time.perf_counter()
    try:
        out = solver(x0=x0, lbx=[0.0] * len(names), ubx=[ca.inf] * len(names), lbg=lbg, ubg=ubg)
        st = solver.stats()
        ret, iters = st["return_status"], st["iter_count"]
        vals = dict(zip(names, np.asarray(out["x"], float).ravel()))
    except RuntimeError as exc:
        ret, iters, vals = f"exception: {exc}", 0, None
    elapsed = time.perf_counter() - t0
    res: dict[str, Any] = {"return_status": ret, "iterations": iters, "time_s": elapsed, "gains": vals}
    if vals is not None and all(v > 0 for v in vals.values()):
        try:
            gains = gains_at(r, vals)
            checks, stable = check_all(r, gains)
            res.update(stable=stable, violated=[c.name for c in checks if not c.ok], objective=objective_value(r, gains))
        except sea_tune.SeaTuneError as exc:
            res.update(stable=False, violated=["invalid gains"], objective=None, error=str(exc))
    else:
        res.update(stable=False, violated=["non-positive or missing gains"], objective=None)
    res["meets_spec"] = bool(res.get("stable")) and not res["violated"]
    return res


def tuned(repeat: int) -> dict[str, Any]:
    """sea_tune's solve: best-of wall time of the core solve and of the whole CLI process."""
    times, res = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        res = solve(None, "cpid")
        times.append(time.perf_counter() - t0)
    proc = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "sea_tune.cli", "solve", "--controller", "cpid"], check=True, capture_output=True)
        proc.append(time.perf_counter() - t0)
    assert res is not None
    return {
        "status": res.status,
        "objective": res.objective,
        "iterations": res.solver.get("iterations"),
        "rounds": len(res.solver.get("rounds", [])),
        "solve_time_s_best": min(times),
        "solve_time_s_median": float(np.median(times)),
        "process_time_s_best": min(proc),
        "process_time_s_median": float(np.median(proc)),
        "gains": res.gains.as_dict(),
        "mean_abs_z_db": res.report.impedance_db_mean,
        "reference_mean_abs_z_db": res.reference.impedance_db_mean,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--cap", type=float, default=180.0, help="wall-time cap of the naive IPOPT run, s")
    ap.add_argument("--json", metavar="FILE")
    args = ap.parse_args(argv)
    m = machine()
    print(f"machine: {m}")
    t = tuned(args.repeat)
    print(f"sea_tune : status {t['status']}, objective {t['objective']:.4f} dB, {t['iterations']} IPOPT iterations "
          f"in {t['rounds']} grid rounds; core solve best {t['solve_time_s_best']:.3f} s (median {t['solve_time_s_median']:.3f}); "
          f"whole process best {t['process_time_s_best']:.3f} s (median {t['process_time_s_median']:.3f})")
    n = naive(args.cap)
    obj = "n/a" if n.get("objective") is None else f"{n['objective']:.4f} dB"
    print(f"naive    : IPOPT {n['return_status']}, {n['iterations']} iterations, {n['time_s']:.2f} s; objective {obj}; "
          f"stable {n.get('stable')}; violates {n['violated'] or 'nothing'}; meets the spec: {n['meets_spec']}")
    print(f"ratio    : naive time / sea_tune core solve = {n['time_s'] / t['solve_time_s_best']:.1f}x")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"machine": m, "sea_tune": t, "naive": n}, fh, indent=2, default=str)
    return 0


if __name__ == "__main__":
    sys.exit(main())
