"""The outcome of checking one constraint, the noise-RMS check both models share, and the interface of a
model's verification (:mod:`~sea_tune.tuning.verify`, :mod:`~sea_tune.tuning.verify_sampled`)."""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from ..analysis.metrics import total_noise_rms
from ..design.rules import closed_loop
from ..model.gains import Gains
from .constraints import Constraint
from .formulation import Resolved


@dataclass(frozen=True)
class Check:
    """Outcome of the exact check of one constraint.

    ``slack`` is the normalised distance to the bound (>= 0 when met; for a
    passivity constraint the minimum of ``cos(phase Z)``); ``violations`` are
    frequencies (Hz) where it is violated, for the next round of the grid
    (times in s for a step-response target); ``proof`` the figures of a step
    target's proof (:meth:`~sea_tune.analysis.step_proof.StepProof.to_dict`), for the result.
    """

    name: str
    ok: bool
    slack: float
    violations: tuple[float, ...]
    proof: Mapping[str, Any] | None = None


def verify_integral(con: Constraint, r: Resolved, gains: Gains, loop: Any = None) -> Check:
    """``noise_rms``: the total RMS noise of the report (its adaptive integral, not the NLP's fixed nodes) against the bound.

    ``loop`` is the nominal loop on the problem's model, built here if not
    given. Not a proof: a numerical integral to about 1e-9 relative, far
    inside the NLP's margin :attr:`~sea_tune.tuning.tolerances.Tolerances.quadrature`.
    """
    if loop is None:
        loop = closed_loop(r.controller, r.problem, gains)  # the float loop of either model
    sig = {s: r.problem.sensors.sigma(s) for s in loop.T}
    total = total_noise_rms(loop.noise_rms(r.problem.analysis.noise_band_hz, sig))
    bound = math.sqrt(con.c)
    return Check(con.name, bool(total <= bound), 1.0 - total * total / con.c, ())  # normalised like the others: c is the bound squared


class Verification(ABC):
    """A model's verification of a tuned answer: every constraint, the passivity certificate, and their words."""

    @abstractmethod
    def check_all(self, r: Resolved, gains: Gains) -> tuple[list[Check], bool]:
        """Every constraint's check (exact or proved), and whether the loop is stable (in every scenario)."""

    @abstractmethod
    def certify(self, r: Resolved, gains: Gains) -> tuple[Any, Any]:
        """``(certificate, report)``: the passivity verdict of the tuned loop and its analysis report."""

    @abstractmethod
    def scenarios(self, r: Resolved, gains: Gains, checks: list[Check] | None = None) -> list[dict[str, Any]]:
        """Every scenario's stability margin and passivity figures, for the result (what held, and how closely).

        ``checks`` are the answer's verified checks: where they prove passivity in
        every scenario already, it is not proved again.
        """

    @abstractmethod
    def words(self, r: Resolved, cert: Any) -> tuple[str, str]:
        """``(verified, passive)``: how the constraints and passivity were decided, in words, for the result's message."""
