"""The backend interface: capabilities, one frozen result type, sessions across rounds.

A backend solves one :class:`~sea_tune.tuning.formulation.Resolved` problem on
the current frequency grids and returns one frozen :class:`BackendResult`;
the cutting-plane loop (:mod:`sea_tune.tuning.loop`) verifies its candidates
exactly and refines the grids. Each backend declares what it accepts:

* ``"any"``: any set of free gains (the NLP);
* ``"alpha"``: an add-on's alpha alone, everything else fixed;
* ``"outer"``: the cascaded PID's outer gains, polishing a feasible start;

and the models it poses (``models``: the registry offers it for those only).

Solver libraries (casadi, cvxpy) are imported inside the backends' methods,
so choosing a backend imports nothing heavy, and ``solve`` imports only the
solver it runs. The registry is :mod:`sea_tune.tuning.backends`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from ...status import Status
from ..check import Check
from ..formulation import RUN_DEFAULTS, Resolved, RunOptions


@dataclass(frozen=True)
class BackendResult:
    """One backend round on the current grids.

    Attributes
    ----------
    status : Status
        :attr:`Status.OPTIMAL` when the solver reached an optimum of the
        gridded problem (not yet verified), else the mapped failure.
    candidates : tuple of dict
        Free-gain values of the solver's optima, best objective first.
    raw_status : tuple of str
        The solver's own statuses, one per solve of the round.
    constant : tuple of str
        Constraints the free gains cannot move (their verdict is final).
    message : str
        For a failure: what went wrong, in words.
    info : dict
        Plain data recorded in the result's ``solver`` field for this round.
    """

    status: Status
    candidates: tuple[Mapping[str, float], ...] = ()
    raw_status: tuple[str, ...] = ()
    constant: tuple[str, ...] = ()
    message: str = ""
    info: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Infeasibility:
    """What a backend's elastic (phase-1) problem found after its solver declared the gridded problem infeasible.

    Attributes
    ----------
    solver : str
        The solver, in words (``"IPOPT"``).
    found : bool
        The elastic problem was solved from some start (False: the diagnosis failed too).
    feasible : bool
        Its total slack is zero to the solver's tolerance: a feasible grid point exists.
    slacks : dict
        ``{constraint name: normalised miss}`` at the least-violating point, in the constraints' order.
    log_values : tuple of float
        The free gains' logarithms at that point (in the order of ``Resolved.free``, not clipped).
    """

    solver: str
    found: bool
    feasible: bool = False
    slacks: Mapping[str, float] = field(default_factory=dict)
    log_values: tuple[float, ...] = ()


class Session(ABC):
    """The state of one backend across the rounds of one solve (warm starts, built solvers).

    Attributes
    ----------
    info : dict
        Plain data for the result's ``solver`` field (method, iterations, ...).
    """

    info: dict[str, Any]

    def prepare(self, grids: dict[str, np.ndarray]) -> None:  # noqa: B027 - an optional hook, not abstract
        """Adjust the initial grids before the first round (default: leave them)."""

    @abstractmethod
    def round(self, grids: Mapping[str, np.ndarray], refined: Sequence[Check]) -> BackendResult:
        """Solve on ``grids``; ``refined`` are the checks whose violations were just added to them."""

    def start(self, grids: Mapping[str, np.ndarray]) -> BackendResult:
        """The first round: every candidate is the head of its own trajectory (default: one :meth:`round`)."""
        return self.round(grids, [])

    def refine(self, k: int, grids: Mapping[str, np.ndarray], refined: Sequence[Check]) -> BackendResult:
        """Re-solve trajectory ``k`` (an index into :meth:`start`'s candidates) on its own refined ``grids``.

        The first candidate of the result continues the trajectory. Default:
        one :meth:`round` (a backend with a single trajectory).
        """
        return self.round(grids, refined)

    def diagnose(self) -> Infeasibility | None:
        """After the solver declared the first round infeasible: what its elastic problem finds (default: None, no diagnosis)."""
        return None


class Backend(ABC):
    """A solver the tuner can use: capabilities as class attributes, a status table, a session factory."""

    #: registry key
    name: ClassVar[str]
    #: the ``tune.method`` family it belongs to: "nlp" or "convex"
    method: ClassVar[str]
    #: what it accepts: "any", "alpha" or "outer"
    accepts: ClassVar[str]
    #: the models it poses (``Resolved.model``); the registry offers it for these only
    models: ClassVar[frozenset[str]]
    #: True if it only improves a feasible answer from another backend
    needs_start: ClassVar[bool] = False
    #: the solver's statuses mapped onto sea_tune's vocabulary
    STATUS_MAP: ClassVar[Mapping[str, Status]] = {}

    @abstractmethod
    def applies(self, r: Resolved) -> bool:
        """Whether this backend can solve ``r`` (its controller and free gains), on a model in :attr:`models`."""

    def map_status(self, raw: str) -> Status:
        """The sea_tune status of a raw solver status (unknown ones are solver errors)."""
        return self.STATUS_MAP.get(raw, Status.SOLVER_ERROR)

    @abstractmethod
    def session(self, r: Resolved, start: Mapping[str, float] | None = None, *, opts: RunOptions = RUN_DEFAULTS,
                cache: Any = None) -> Session:
        """A new session on ``r``, optionally from the free-gain values ``start``.

        ``opts`` are the solve's run options (warm start, split starts);
        ``cache`` is the caller's solver cache, for a backend that keeps built
        solvers (the NLP's :class:`~sea_tune.tuning.backends.ipopt.NLPCache`),
        None for the backend's default.
        """

    def __repr__(self) -> str:
        return f"<backend {self.name}>"
