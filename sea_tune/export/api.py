"""The export as one call: program, certificate of the flashed coefficients, refusals and warnings, text."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .adaptation import adaptation_screen
from .certify import certify_program
from .firmware import HeaderInfo, to_c, to_json

__all__ = ["Export", "export_controller"]


@dataclass(frozen=True)
class Export:
    """What :func:`export_controller` made.

    Attributes
    ----------
    text : str
        The JSON document or C header (written only if ``refusal`` is None or the export is forced).
    refusals : tuple of str
        Why the export should not be flashed (each one means exit 1 without ``--force``).
    certificate : dict
        :meth:`~sea_tune.export.certify.FlashedCertificate.to_dict`.
    """

    text: str
    refusals: tuple[str, ...]
    certificate: dict[str, Any]


def export_controller(controller: Any, problem: Any, gains: Any, *, fmt: str, cmsis: bool = False, prefix: str = "sea",
                      filename: str | None = None, solve_status: str | None = None, force: bool = False,
                      adapt: bool = True, adapt_b: bool = False) -> Export:
    """Build the program, certify its coefficients as the header rounds them, and write it as ``fmt``.

    Refusals: the rounded coefficients are not stable or not passive on the
    certified band; MRAC's adaptation diverges in the screen
    (:func:`~sea_tune.export.adaptation.adaptation_screen`); the gains come
    from a solve result that was not certified (``solve_status``). With
    ``force`` each refusal is written into the output as a warning.
    """
    from ..bench.program import build_program

    version = _version()

    prog = build_program(controller, problem.plant, gains, problem.implementation, adapt=adapt, adapt_b=adapt_b)
    cert = certify_program(prog, controller, problem, gains, single=cmsis)
    refusals = []
    if not cert.ok:
        refusals.append(f"the exported coefficients, rounded to {cert.precision}, lose the certificate: {cert.reason}")
    screen = adaptation_screen(prog, controller, problem, gains)
    if screen is not None and screen["diverged"]:
        refusals.append(screen["reason"])
    if solve_status not in (None, "optimal"):
        refusals.append(f"the gains are a sea-tune solve result with status {solve_status} (not certified)")
    warnings = tuple(f"exported with --force although {r}" for r in refusals) if force else ()
    cd = cert.to_dict()
    if fmt == "json":
        meta = {"problem": problem.name, "gains": gains.as_dict(), "certificate": cd, "warnings": list(warnings),
                "version": version}
        if screen is not None:
            meta["adaptation_screen"] = screen
        text = to_json(prog, cmsis=cmsis, meta=meta)
    else:
        info = HeaderInfo(filename=None if filename is None else Path(filename).name, version=version, gains=gains.as_dict(), certificate=cd,
                          warnings=warnings)
        text = to_c(prog, cmsis=cmsis, prefix=prefix, meta={"problem": problem.name}, info=info)
    return Export(text, tuple(refusals), cd)


def _version() -> str:
    """The installed package's version (the package root is not imported from below it)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("sea_tune")
    except PackageNotFoundError:
        return "unknown"
