"""``sea-tune analyze``: the paper's controllers with their analytic or reference gains."""

from __future__ import annotations

import argparse
import json

NAME = "analyze"
HELP = "analyse controllers with their analytic or reference gains"


def add_arguments(a: argparse.ArgumentParser) -> None:
    """The subcommand's options."""
    a.add_argument("--problem", metavar="FILE", help="TOML problem file (default: built-in Symbitron SEA)")
    a.add_argument(
        "--controller", metavar="NAME", nargs="+", action="extend",
        help="controllers to analyse (default: the paper's nine); e.g. pd-dob fsft-af cpid",
    )
    a.add_argument("--ideal", action="store_true",
                   help="the ideal continuous model of the paper's Section 3 (ignore the problem's [implementation] table)")
    a.add_argument("--response", metavar="N", nargs="?", type=int, const=100, default=None,
                   help="with --json, add each controller's H and Z at N log-spaced frequencies (default 100)")
    a.add_argument("--settling-band", metavar="FRACTION", default="0.02",
                   help="the step response's settling band, a fraction of the final value in (0, 1) (default 0.02: 2 %%)")
    a.add_argument("--json", action="store_true", help="print a JSON document instead of a table")
    from . import _report

    _report.add_arguments(a)


def run(args: argparse.Namespace) -> int:
    """Analyse and print; exit code 0."""
    from ..design.analyze import analyze
    from ..errors import SeaTuneError
    from . import _report
    from ._format import format_model, format_reports, format_steps, parse_fraction
    from ._problem import check_sizes, load

    check_sizes(args)
    _report.preflight(args)
    if args.response is not None and not args.json:
        raise SeaTuneError("--response adds H and Z to the JSON report, which the table does not show: add --json")
    prob, _ = load(args.problem)  # the [tune] table too: every command judges the file alike
    settling = parse_fraction("--settling-band", args.settling_band)
    res = analyze(prob, args.controller, ideal=args.ideal, response=args.response, settling_band=settling)
    _report.write(args, res, prob)
    if args.json:
        print(json.dumps(res.to_dict(), indent=2))
        return 0
    print(f"problem: {res.problem}; {format_model(res.implementation)}")
    print(format_reports(res.controllers))
    print(format_steps(res.controllers))
    for name, why in res.skipped.items():
        print(f"skipped {name}: {why}")
    band = "on the passivity band" if res.implementation else "at all frequencies"
    print(f"|Z| dB: mean of 20 log10|Z| over the impedance band; min ReZ in N m s/rad {band}; delay margin in ms")
    print(f"step: torque for a unit step of tau_d{' (continuous spring torque, between samples too)' if res.implementation else ''}; "
          f"rise 10-90 %; settling within {100 * settling:g} % of the final value")
    return 0
