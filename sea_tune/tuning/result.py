"""The result of a tuning: :class:`TuneResult`, its JSON form and its atomic file output."""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

from .._io import json_safe, write_atomic
from ..analysis.sampled import SampledPassivity
from ..analysis.summary import LoopSummary
from ..exact.passivity import PassivityCertificate
from ..model.controllers import get_controller
from ..model.gains import Gains
from ..status import Status


@dataclass(frozen=True)
class TuneResult:
    """Outcome of :func:`solve`.

    Attributes
    ----------
    status : Status
        One of :class:`~sea_tune.status.Status` (a string); ``"optimal"`` only when every constraint of
        the spec (passivity included, unless the spec waives it) was verified
        exactly.
    controller : str
    gains : Gains or None
        The tuned gains (for a failure: the best point found, if any).
    report : LoopSummary or None
        Every metric ``sea-tune analyze`` reports, for ``gains``.
    objective : float or None
        Mean of 20 log10 |Z| over log-frequency on the impedance band (dB
        re 1 N m s/rad), plus the noise penalty if weighted: the sum of
        ``objective_parts``.
    binding : list of str
        Constraints met with equality (within 1e-4 relative) and gains at a bound.
    checks : list of dict
        The exact check of every constraint: name, words, ok, slack.
    certificate : PassivityCertificate or SampledPassivity or None
        The exact certificate of the ideal loop, or the proved verdict of the
        sampled loop on its band.
    reference : LoopSummary or None
        The reference design the defaults compare against.
    reference_source : str
    solver : dict
        Method, starts, iterations, IPOPT/Clarabel statuses, grid cuts, times.
    solve_time_s : float
        Wall time of the whole solve, s.
    message : str
        One paragraph for people: what happened, and for a failure, why.
    spec : dict
    """

    status: Status
    controller: str
    gains: Gains | None
    report: LoopSummary | None
    objective: float | None
    binding: list[str]
    checks: list[dict[str, Any]]
    certificate: PassivityCertificate | SampledPassivity | None
    reference: LoopSummary | None
    reference_source: str
    solver: dict[str, Any]
    solve_time_s: float
    message: str
    spec: dict[str, Any] = field(default_factory=dict)
    #: the problem's [implementation] table, echoed (None: the ideal model)
    implementation: dict[str, Any] | None = None
    #: ``{"impedance_db": ..., "noise_penalty": ...}``, the two parts of ``objective``
    objective_parts: dict[str, float] | None = None
    #: every scenario's stability margin and passivity figures for ``gains`` (see :meth:`Verification.scenarios`)
    scenarios: list[dict[str, Any]] = field(default_factory=list)
    #: what is proved over the model-error box and what is sampled inside it (None: ``tune.robustness = 0``;
    #: see :func:`sea_tune.tuning.robust.box_record`)
    robustness: dict[str, Any] | None = None
    #: the largest excess of the tuned |Z| over the reference's in the impedance band, and where
    #: (:func:`sea_tune.tuning.robust.impedance_excess`); None without gains
    impedance_excess: dict[str, Any] | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "status", Status(self.status))

    @property
    def success(self) -> bool:
        """True only for a certified answer (status optimal)."""
        return self.status == Status.OPTIMAL

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: the ``analyze --json`` controller object plus the tuning fields."""
        base = self.report.to_dict() if self.report is not None else {"name": self.controller}
        if self.report is None and self.gains is not None:
            base["gains"] = self.gains.as_dict()
        base.update(
            status=self.status,
            objective=self.objective,
            objective_parts=self.objective_parts,
            solve_time_s=self.solve_time_s,
            binding=list(self.binding),
            checks=self.checks,
            certificate=None if self.certificate is None else _cert_dict(self.certificate),
            reference={"source": self.reference_source, "report": None if self.reference is None else self.reference.to_dict()},
            solver=self.solver,
            message=self.message,
            spec=self.spec,
            model="ideal" if self.implementation is None else "implementation",
            implementation=self.implementation,
            scenarios=self.scenarios,
        )
        if self.robustness is not None:  # absent for a nominal design
            base["robustness"] = self.robustness
        base["impedance_excess"] = self.impedance_excess
        return json_safe(base)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> TuneResult:
        """Inverse of :meth:`to_dict`."""
        ctrl = get_controller(d["name"])
        gains = ctrl.gains_from_dict(d["gains"]) if d.get("gains") is not None else None
        rep = _report_from_dict(d) if "bandwidth_hz" in d else None
        ref = d.get("reference") or {}
        cert = d.get("certificate")
        return cls(
            status=d["status"],
            controller=d["name"],
            gains=gains,
            report=rep,
            objective=d.get("objective"),
            binding=list(d.get("binding", [])),
            checks=list(d.get("checks", [])),
            certificate=None if cert is None else _cert_from_dict(cert),
            reference=None if ref.get("report") is None else _report_from_dict(ref["report"]),
            reference_source=ref.get("source", ""),
            solver=dict(d.get("solver", {})),
            solve_time_s=float(d.get("solve_time_s", 0.0)),
            message=d.get("message", ""),
            spec=dict(d.get("spec", {})),
            implementation=d.get("implementation"),
            objective_parts=d.get("objective_parts"),
            scenarios=list(d.get("scenarios", [])),
            robustness=d.get("robustness"),
            impedance_excess=d.get("impedance_excess"),
        )

    def to_json(self) -> str:
        """The JSON text of :meth:`to_dict`."""
        return json.dumps(self.to_dict(), indent=2)

    def write(self, path: str | Path, *, field: str = "path") -> Path:
        """Write the JSON atomically: a temporary file in the same folder, then a rename.

        Whatever the status: the CLI's rule of writing only certified results
        is the CLI's (``--out-always``).

        Parameters
        ----------
        path : str or Path
            A regular file, new or existing; the rules (symlinks followed,
            special files refused, modes kept) are those of
            :func:`sea_tune._io.write_atomic`, which also lists the errors.
        field : str
            How error messages name the setting, e.g. ``"--out"``.

        Returns
        -------
        Path
            The file written (the symlink's target for a symlink).
        """
        return write_atomic(path, self.to_json() + "\n", field)


def _cert_dict(c: PassivityCertificate | SampledPassivity) -> dict[str, Any]:
    return asdict(c)


def _cert_from_dict(d: Mapping[str, Any]) -> PassivityCertificate | SampledPassivity:
    """Either certificate from its JSON (the sampled one has a band)."""
    if "band_hz" in d:
        return SampledPassivity(**{**d, "band_hz": tuple(_inf(x) for x in d["band_hz"])})
    return PassivityCertificate(**{k: _inf(v) if k == "min_re_z_hz" else v for k, v in d.items()})


def _inf(x: Any) -> Any:
    return math.inf if x is None else x


def _report_from_dict(d: Mapping[str, Any]) -> LoopSummary:
    names = {f.name for f in fields(LoopSummary)}
    kw = {k: d[k] for k in names if k in d}
    for k in ("min_re_z_hz", "bandwidth_hz", "resonance_peak_db", "dc_gain", "min_re_z", "valid_below_hz"):
        if k in kw and kw[k] is None:
            kw[k] = math.inf if k in ("min_re_z_hz", "bandwidth_hz", "valid_below_hz") else math.nan
    if "passivity_band_hz" in kw:
        kw["passivity_band_hz"] = tuple(_inf(x) for x in kw["passivity_band_hz"])
    if "margins" in kw:
        kw["margins"] = {k: _inf(x) for k, x in kw["margins"].items()}
    return LoopSummary(**kw)
