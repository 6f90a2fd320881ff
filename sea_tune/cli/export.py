"""``sea-tune export``: the discrete-time controller for firmware, as JSON or a C header."""

from __future__ import annotations

import argparse
import sys

NAME = "export"
HELP = "export the discrete-time controller as JSON or a C header with a step function"


def add_arguments(a: argparse.ArgumentParser) -> None:
    """The subcommand's options."""
    a.add_argument("--controller", metavar="NAME", required=True, help="controller, e.g. pd-dob")
    a.add_argument("--problem", metavar="FILE", help="TOML problem file (default: built-in Symbitron SEA); needs [implementation]")
    a.add_argument("--gains", metavar="FILE.json",
                   help="gains as a JSON object {name: value} or a sea-tune solve --out result (default: analytic tuning)")
    a.add_argument("--format", choices=("json", "c"), required=True, help="json document or C header")
    a.add_argument("--cmsis", action="store_true", help="CMSIS-DSP DF1 biquads (a1, a2 negated), single precision")
    a.add_argument("--prefix", metavar="NAME",
                   help="C identifier starting every name in the header (default: the --out file's stem, else sea)")
    a.add_argument("--force", action="store_true",
                   help="export even when the rounded coefficients lose the certificate, MRAC's adaptation diverges "
                        "or the gains are not certified (the header and stderr then carry a warning)")
    a.add_argument("--out", metavar="FILE", help="write to FILE (atomically) instead of printing")


def run(args: argparse.Namespace) -> int:
    """Export; exit code 0, or 1 when refused (nothing written; ``--force`` writes it with warnings, exit 0)."""
    from .._io import write_atomic
    from ..bench.plant import BenchSettings
    from ..errors import ParameterError
    from ..export.api import export_controller
    from ..export.firmware import check_prefix, prefix_for
    from ..model.controllers import get_controller
    from ._problem import load, read_gains_file

    # the paths themselves were checked by main before any work (cli.main.PATHS)
    prefix = check_prefix(args.prefix) if args.prefix is not None else prefix_for(args.out)
    prob, _ = load(args.problem)
    if prob.implementation is None:
        raise ParameterError("export needs the problem's [implementation] table (sample_hz, delay, filters, leak)")
    ctrl = get_controller(args.controller)
    status = None
    if args.gains:
        gains, status = read_gains_file(args.gains, ctrl, prob)
    else:
        from ..design.rules import analytic_gains

        gains = analytic_gains(ctrl, prob)
    s = BenchSettings.from_problem(prob)
    ex = export_controller(ctrl, prob, gains, fmt=args.format, cmsis=args.cmsis, prefix=prefix, filename=args.out,
                           solve_status=status, force=args.force, adapt=s.adapt, adapt_b=s.adapt_b)
    if ex.refusals and not args.force:
        for r in ex.refusals:
            print(f"sea-tune export: refused: {r}", file=sys.stderr)
        print("sea-tune export: nothing was written; --force exports it anyway, with a warning", file=sys.stderr)
        return 1
    for r in ex.refusals:
        print(f"sea-tune export: WARNING: exported with --force although {r}", file=sys.stderr)
    if args.out is not None:
        write_atomic(args.out, ex.text, "--out")
    else:
        sys.stdout.write(ex.text if ex.text.endswith("\n") else ex.text + "\n")
    return 0
