"""Command-line interface: ``sea-tune analyze`` and ``sea-tune solve``.

Each subcommand parses its arguments, calls one API function and formats the
result. User errors (:class:`~sea_tune.errors.SeaTuneError`) print one line to
stderr and exit with code 2, without a traceback.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from typing import Any

from .errors import SeaTuneError

EXIT_USER_ERROR = 2


def _fmt(x: Any, spec: str = ".4g") -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "inf" if isinstance(x, float) and x > 0 else "-"
    return format(x, spec)


def _gains_text(g: dict[str, float]) -> str:
    skip = {"b_hat", "c_hat", "rho", "sigma", "reference_damping"}
    return " ".join(f"{k}={_fmt(v, '.5g')}" for k, v in g.items() if k not in skip)


def format_reports(reports: Sequence[Any]) -> str:
    """A readable table of :class:`~sea_tune.analysis.ControllerReport` objects."""
    head = ["controller", "BW Hz", "peak dB", "passive", "min ReZ", "at Hz", "|Z| dB", "noise rms N m (tau / qdot / thetaddot)"]
    rows = []
    for r in reports:
        noise = " / ".join(_fmt(r.noise_rms.get(s), ".3g") for s in ("torque", "motor_velocity", "output_acceleration"))
        rows.append([
            r.name,
            _fmt(r.bandwidth_hz, ".4f"),
            _fmt(r.resonance_peak_db, ".3f"),
            "yes" if r.passive else "NO",
            _fmt(r.min_re_z, ".3g"),
            _fmt(r.min_re_z_hz, ".3g"),
            _fmt(r.impedance_db_mean, ".2f"),
            noise,
        ])
    widths = [max(len(str(x)) for x in col) for col in zip(head, *rows)]
    line = lambda cells: "  ".join(str(c).ljust(w) for c, w in zip(cells, widths)).rstrip()  # noqa: E731
    out = [line(head), line(["-" * w for w in widths])] + [line(r) for r in rows]
    out.append("")
    out += [f"{r.name:<10} {_gains_text(r.gains)}" for r in reports]
    return "\n".join(out)


def _cmd_analyze(args: argparse.Namespace) -> int:
    from .analysis import analyze

    res = analyze(args.problem, args.controller)
    if args.json:
        print(json.dumps(res.to_dict(), indent=2))
        return 0
    print(f"problem: {res.problem}")
    print(format_reports(res.controllers))
    for name, why in res.skipped.items():
        print(f"skipped {name}: {why}")
    print("|Z| dB: mean of 20 log10|Z| over the impedance band; min ReZ in N m s/rad")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The ``sea-tune`` argument parser."""
    p = argparse.ArgumentParser(
        prog="sea-tune",
        description="Design, tune and compare certified-passive SEA torque controllers.",
    )
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    a = sub.add_parser("analyze", help="analyse controllers with their analytic or reference gains")
    a.add_argument("--problem", metavar="FILE", help="TOML problem file (default: built-in Symbitron SEA)")
    a.add_argument(
        "--controller", metavar="NAME", nargs="+", action="extend",
        help="controllers to analyse (default: the paper's nine); e.g. pd-dob fsft-af cpid",
    )
    a.add_argument("--json", action="store_true", help="print a JSON document instead of a table")
    a.set_defaults(func=_cmd_analyze)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``sea-tune`` console script."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except SeaTuneError as exc:
        print(f"sea-tune {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_USER_ERROR
    except BrokenPipeError:  # e.g. piped into `head`
        return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
