"""Benchmark: the default ``sea-tune solve`` over the actuator zoo, ``problems/zoo/*.toml``.

Every zoo actuator (13 published or estimated SEA designs, 1e-3 to 5 kg m^2,
5 to 20,000 N m/rad, targets 0.5 to 4 times the natural frequency, 1, 2 and
4 kHz, no ``[cpid]`` table) is tuned with each of cpid, pd-dob, pd and fsft-af
by ``st.solve(problem, name)`` with the problem's default spec, as the command
line does. Each row records the status, the objective (mean 20 log10 |Z| over
the impedance band, dB), the wall time and, for a non-optimal answer, its
message, and for an optimal one its robustness study (``sea-tune robust``: +-10 % inertia, damping
and stiffness, the corners and 64 seeded plants; all must be stable and passive). A
:class:`~sea_tune.errors.PhysicalLimitError` raised before solving
(no design of that controller can meet the target) is recorded as
``physical-limit`` with its words.

Run: ``python benchmarks/bench_zoo.py [--only NAME ...] [--json FILE] [--md FILE]``
(defaults ``benchmarks/zoo.json`` and ``benchmarks/zoo.md``).
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import sys
import time
from pathlib import Path
from typing import Any

import sea_tune as st
from sea_tune.errors import PhysicalLimitError, SeaTuneError

ROOT = Path(__file__).resolve().parent.parent
ZOO = sorted((ROOT / "problems" / "zoo").glob("*.toml"))
CONTROLLERS = ("cpid", "pd-dob", "pd", "fsft-af")


def run_one(path: Path, controller: str) -> dict[str, Any]:
    """One default solve of one zoo actuator: status, objective (dB), time (s) and the message."""
    prob = st.load_problem(path)
    t0 = time.perf_counter()
    try:
        res = st.solve(prob, controller)
        status, objective, message = str(res.status), res.objective, res.message
    except PhysicalLimitError as exc:  # said before solving: no design of this controller can meet the target
        status, objective, message = "physical-limit", None, str(exc)
    except SeaTuneError as exc:  # a tool error on a valid problem: recorded, never hidden
        status, objective, message = "error", None, f"{type(exc).__name__}: {exc}"
    robust = None
    if status == "optimal":  # sea-tune robust --error-pct 10 --samples 64: the box's corners and 64 seeded plants
        rep = st.robustness(prob, controller, res.gains, errors={k: 0.1 for k in ("inertia", "damping", "stiffness")}, samples=64)
        good = sum(bool(c.stable and c.passive) for c in rep.cases)
        robust = {"plants": len(rep.cases), "stable_and_passive": good, "all": good == len(rep.cases),
                  "worst_min_re_z": min(c.min_re_z for c in rep.cases)}
    p = prob.plant
    return {"actuator": path.stem, "controller": controller, "status": status, "robust_10pct_64": robust,
            "objective_db": None if objective is None or not math.isfinite(objective) else objective,
            "time_s": time.perf_counter() - t0, "message": message,
            "inertia": p.inertia, "stiffness": p.stiffness, "natural_hz": p.omega_n / (2 * math.pi),
            "target_hz": prob.target.bandwidth_hz, "sample_hz": prob.implementation.sample_hz}


def markdown(rows: list[dict[str, Any]]) -> str:
    """The table of ``benchmarks/zoo.md``: counts first, then one row per solve, then the non-optimal messages."""
    n_opt = sum(r["status"] == "optimal" for r in rows)
    counts: dict[str, int] = {}
    for r in rows:
        counts[r["status"]] = counts.get(r["status"], 0) + 1
    rob = [r["robust_10pct_64"] for r in rows if r.get("robust_10pct_64")]
    n_rob = sum(x["all"] for x in rob)
    out = ["# The actuator zoo: default `sea-tune solve`", "",
           f"{n_opt} of {len(rows)} solves `optimal` ({100 * n_opt / max(1, len(rows)):.1f} %); "
           + ", ".join(f"{k}: {v}" for k, v in sorted(counts.items())) + ".", "",
           f"Robustness of every optimal design (`sea-tune robust`, +-10 % inertia, damping and stiffness, the 8 corners "
           f"and 64 seeded plants): {n_rob} of {len(rob)} are stable and passive on all 73 plants.", "",
           f"Run: `python benchmarks/bench_zoo.py` on {platform.processor() or platform.machine()}, Python "
           f"{platform.python_version()}, 2 cores shared with other jobs (times are indicative).", "",
           "| actuator | J kg m^2 | k N m/rad | f_n Hz | target Hz | rate Hz | controller | status | objective dB | robust +-10 % | time s |",
           "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        obj = "" if r["objective_db"] is None else f"{r['objective_db']:.3f}"
        rb = r.get("robust_10pct_64")
        rbs = "" if not rb else f"{rb['stable_and_passive']}/{rb['plants']}"
        out.append(f"| {r['actuator']} | {r['inertia']:g} | {r['stiffness']:g} | {r['natural_hz']:.3g} | {r['target_hz']:g} | "
                   f"{r['sample_hz']:g} | {r['controller']} | {r['status']} | {obj} | {rbs} | {r['time_s']:.1f} |")
    bad = [r for r in rows if r["status"] != "optimal"]
    if bad:
        out += ["", "## Non-optimal solves", ""]
        out += [f"- **{r['actuator']} / {r['controller']}** ({r['status']}): {r['message']}" for r in bad]
    return "\n".join(out) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="*", help="zoo actuators (file stems) to run; default all")
    ap.add_argument("--json", default=str(ROOT / "benchmarks" / "zoo.json"))
    ap.add_argument("--md", default=str(ROOT / "benchmarks" / "zoo.md"))
    args = ap.parse_args(argv)
    rows = []
    for path in ZOO:
        if args.only and path.stem not in args.only:
            continue
        for c in CONTROLLERS:
            rows.append(run_one(path, c))
            r = rows[-1]
            print(f"{r['actuator']:22s} {c:8s} {r['status']:15s} {r['time_s']:6.1f} s", flush=True)
    Path(args.json).write_text(json.dumps(rows, indent=1) + "\n")
    Path(args.md).write_text(markdown(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
