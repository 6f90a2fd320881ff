"""``sea-tune solve``: tune a controller by optimisation, with an exact passivity certificate."""

from __future__ import annotations

import argparse
import math
import sys

NAME = "solve"
HELP = "tune a controller by optimisation, with an exact passivity certificate"


def add_arguments(so: argparse.ArgumentParser) -> None:
    """The subcommand's options."""
    so.add_argument("--controller", metavar="NAME", default="cpid", help="controller to tune (default: cpid)")
    so.add_argument("--problem", metavar="FILE", help="TOML problem file (default: built-in Symbitron SEA); its [tune] table is the spec")
    so.add_argument("--bandwidth-hz", metavar="F", type=float, help="target bandwidth in Hz (overrides the spec)")
    so.add_argument("--method", choices=("auto", "nlp", "convex"), help="solver path (overrides tune.method)")
    so.add_argument("--seed", type=int, help="seed of the multi-start points (overrides tune.seed)")
    so.add_argument("--robustness", metavar="E", type=float,
                    help="relative model error the design must survive, 0.1 is +-10 %% inertia, damping and stiffness "
                         "(overrides tune.robustness; default 0.1 on the implementation model; 0: the nominal design)")
    so.add_argument("--objective", choices=("mean_db", "max_db"),
                    help="minimise the mean of 20 log10 |Z| over log-frequency on the impedance band (mean_db, the "
                         "default) or its worst value there (max_db); overrides tune.objective")
    so.add_argument("--overshoot-pct", metavar="P", type=float,
                    help="bound the torque step's overshoot to P %% of its final value, proved on the loop of the model in use "
                         "(overrides tune.overshoot_pct)")
    so.add_argument("--ideal", action="store_true",
                    help="tune on the ideal continuous model of the paper's Section 3 (ignore the problem's [implementation] table)")
    so.add_argument("--json", action="store_true", help="print the result as JSON")
    so.add_argument(
        "--out", metavar="FILE",
        help="also write the JSON result to FILE, atomically, if the status is optimal; for any other status an "
             "existing FILE is left untouched and no new one is made. FILE must be a regular file (a symlink is "
             "followed); a folder, FIFO, socket or device is refused",
    )
    so.add_argument(
        "--out-always", action="store_true",
        help="with --out: write the result whatever its status (infeasible, not_certified, ...)",
    )
    from . import _report

    _report.add_arguments(so)


def run(args: argparse.Namespace) -> int:
    """Solve and print; exit code 0 only for a certified answer."""
    from dataclasses import replace

    from .._validate import within
    from ..errors import SeaTuneError
    from ..tuning.solve import solve
    from . import _report
    from ._format import format_solve
    from ._problem import load
    from ._signals import run_interruptibly

    if args.out_always and not args.out:
        raise SeaTuneError("--out-always needs --out FILE")
    _report.preflight(args)
    # --out itself was checked by main before any work (cli.main.PATHS)
    prob, spec = load(args.problem, ideal=args.ideal)
    if args.method is not None:
        spec = replace(spec, method=args.method)
    if args.seed is not None:
        spec = replace(spec, seed=args.seed)
    if args.robustness is not None:
        spec = replace(spec, robustness=args.robustness)
        from ..tuning.scenarios import robustness_of

        robustness_of(prob, spec)  # a robustness the model cannot take is refused before any work
    if args.objective is not None:
        spec = replace(spec, objective=args.objective)
    if args.overshoot_pct is not None:
        spec = replace(spec, overshoot_pct=args.overshoot_pct)  # TuneSpec checks it: finite, positive, within its limit
    if args.bandwidth_hz is not None:
        if not (math.isfinite(args.bandwidth_hz) and args.bandwidth_hz > 0):
            raise SeaTuneError(f"--bandwidth-hz must be a positive number of Hz, got {args.bandwidth_hz!r}")
        within("--bandwidth-hz", args.bandwidth_hz, "frequency")
    # on a worker thread, so that Ctrl-C and SIGTERM stop it even inside IPOPT or Clarabel (see _signals)
    res = run_interruptibly(solve, prob, args.controller, spec, bandwidth_hz=args.bandwidth_hz)
    if not args.json:  # the summary first, so that a failed write still shows what was found
        print(format_solve(res))
    _report.write(args, res, prob)  # first (any status: a failed tuning's report shows its best point and why), so
    # that an interrupt while it is drawn leaves no file at all
    if args.out:
        if res.success or args.out_always:
            res.write(args.out, field="--out")
        else:
            print(f"sea-tune solve: {args.out} not written: status {res.status}, and --out writes only a "
                  "certified (optimal) result; --out-always writes any", file=sys.stderr)
    if args.json:  # after the writes: on a write error the one JSON object is the error's
        print(res.to_json())
    return 0 if res.success else 1
