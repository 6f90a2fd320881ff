"""``sea-tune robust``: how one tuning fares under errors in the plant's parameters."""

from __future__ import annotations

import argparse

NAME = "robust"
HELP = "robustness of a tuning to plant-parameter errors: corners and samples of the error box"


def add_arguments(a: argparse.ArgumentParser) -> None:
    """The subcommand's options."""
    a.add_argument("--controller", metavar="NAME", required=True, help="controller, e.g. cpid or fsft")
    a.add_argument("--gains", metavar="FILE.json",
                   help="gains as a JSON object {name: value} or a sea-tune solve --out result (default: the analytic tuning)")
    a.add_argument("--error-pct", metavar="P", type=float, default=10.0, help="relative error of each varied parameter, %% (default 10)")
    a.add_argument("--vary", metavar="PARAM", action="append", choices=("inertia", "damping", "stiffness"),
                   help="a parameter to vary (repeat; default inertia and stiffness)")
    a.add_argument("--samples", metavar="N", type=int, default=32, help="seeded samples of the error box besides its corners (default 32)")
    a.add_argument("--seed", type=int, default=0, help="seed of the samples (default 0)")
    a.add_argument("--problem", metavar="FILE", help="TOML problem file (default: built-in Symbitron SEA)")
    a.add_argument("--ideal", action="store_true", help="the ideal continuous model (ignore the problem's [implementation] table)")
    a.add_argument("--workers", metavar="N", type=int, help="analyse the plants on a pool of N processes")
    a.add_argument("--scheduler", metavar="ADDRESS", help="analyse the plants on the Dask cluster at ADDRESS")
    a.add_argument("--json", action="store_true", help="print the report as JSON")
    a.add_argument("--out", metavar="FILE", help="also write the JSON report to FILE, atomically")
    from . import _report

    _report.add_arguments(a)


def run(args: argparse.Namespace) -> int:
    """Analyse and print; exit code 0 when every plant is stable and passive, else 1."""
    import math

    from ..errors import SeaTuneError
    from ..fronts.executors import make_executor
    from ..fronts.robust import robustness
    from ..model.controllers import get_controller
    from . import _report
    from ._format import format_robustness
    from ._problem import check_sizes, load, load_gains_file
    from ._progress import progress_bar
    from ._signals import run_interruptibly

    check_sizes(args)  # the paths themselves were checked by main before any work (cli.main.PATHS)
    if not (math.isfinite(args.error_pct) and 0 < args.error_pct < 100):
        raise SeaTuneError(f"--error-pct must be a percentage between 0 and 100, got {args.error_pct!r}")
    _report.preflight(args)
    prob, _ = load(args.problem, ideal=args.ideal)
    ctrl = get_controller(args.controller)
    gains = load_gains_file(args.gains, ctrl, prob) if args.gains else None
    errors = {k: args.error_pct / 100.0 for k in (args.vary or ("inertia", "stiffness"))}
    robustness(prob, ctrl.name, gains, errors, samples=0, corners=False)  # bad input raises here, on the nominal plant only
    progress = None if args.json else progress_bar(f"sea-tune robust {ctrl.name}", unit="plants", delay_s=1.0)
    with make_executor(args.workers, args.scheduler) as ex:
        rep = run_interruptibly(robustness, prob, ctrl.name, gains, errors, args.samples, True, seed=args.seed,
                                executor=ex, progress=progress)
    _report.write(args, rep, prob)  # before --out: an interrupt while it is drawn leaves no file
    text = rep.to_json()
    if args.out:
        rep.write(args.out, field="--out")
    print(text if args.json else format_robustness(rep))
    return 0 if rep.stable_fraction == 1.0 and rep.passive_fraction == 1.0 else 1
