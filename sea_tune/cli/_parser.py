"""The ``sea-tune`` argument parser, imported only once the signal handlers are in (see :mod:`.main`)."""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from types import ModuleType
from typing import NoReturn


class UsageError(Exception):
    """A command-line usage error, raised instead of argparse's exit so that main() reports it."""

    def __init__(self, parser: argparse.ArgumentParser, message: str) -> None:
        super().__init__(message)
        self.parser = parser


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        raise UsageError(self, message)


def build_parser(subcommands: Sequence[ModuleType]) -> argparse.ArgumentParser:
    """The ``sea-tune`` argument parser, one sub-parser per module of ``subcommands``."""
    p = _Parser(
        prog="sea-tune",
        description="Design, tune and compare certified-passive SEA torque controllers.",
        epilog="Exit codes: 0 success, 1 solve failed (infeasible, not_certified, ...), 2 user error, "
               "130 SIGINT, 143 SIGTERM. Under --json every outcome prints one JSON object.",
    )
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for mod in subcommands:
        sp = sub.add_parser(mod.NAME, help=mod.HELP, description=mod.HELP)
        mod.add_arguments(sp)
        sp.set_defaults(func=mod.run)
    return p
