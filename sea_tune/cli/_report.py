"""``--report DIR [--force]``, shared by the subcommands that write a report (see :mod:`sea_tune.report`)."""

from __future__ import annotations

import argparse
from typing import Any


def add_arguments(a: argparse.ArgumentParser) -> None:
    """The report's two options."""
    a.add_argument("--report", metavar="DIR",
                   help="also write a report as the new folder DIR: index.html (self-contained, opens from disk), "
                        "report.md, and every figure as DIR/NAME.svg and .png; atomically (needs sea_tune[plot])")
    a.add_argument("--force", action="store_true", help="with --report: replace DIR if it is an earlier report")


def preflight(args: argparse.Namespace) -> None:
    """Before any work: matplotlib is there and DIR can be written (a user error, exit 2, otherwise)."""
    from importlib.util import find_spec

    from ..errors import SeaTuneError

    if args.force and args.report is None:
        raise SeaTuneError("--force replaces an earlier report: give --report DIR too")
    if args.report is None:
        return
    if find_spec("matplotlib") is None:
        raise SeaTuneError("--report needs matplotlib, which is not installed: pip install 'sea_tune[plot]'")
    from ..report.folder import check_report_dir

    check_report_dir(args.report, args.force)


def write(args: argparse.Namespace, result: Any, problem: Any, gains: Any = None) -> None:
    """Write the report of ``result`` if ``--report`` was given (drawn first, then the folder renamed into place)."""
    if args.report is None:
        return
    from ..report.assemble import build_report
    from ..report.folder import write_files

    rep = build_report(result, problem, gains=gains, command=f"sea-tune {args.command}")
    write_files(rep.files(parallel=True), args.report, args.force)  # two cores: PNGs drawn beside the SVGs
