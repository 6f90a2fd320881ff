"""IPOPT's options for the tuner's NLPs, as one frozen settings record."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class IpoptSettings:
    """The options every NLP of a solve is built with (the defaults are the tuner's tested values).

    Two settings records that differ give two NLPs: the settings are part of
    the cache key (:func:`~sea_tune.tuning.backends.ipopt.cache.structure_key`).
    """

    #: IPOPT's output level (0: silent; 5: every iteration)
    print_level: int = 0
    #: suppress IPOPT's start-up banner ("yes" or "no")
    suppress_banner: str = "yes"
    #: CasADi's own timing summary after each solve
    print_time: bool = False
    #: IPOPT's convergence tolerance on the scaled NLP error
    tol: float = 1e-9
    #: the looser tolerance IPOPT accepts after several iterations that fail ``tol`` (then "Solved_To_Acceptable_Level")
    acceptable_tol: float = 1e-7
    #: iterations per solve before "Maximum_Iterations_Exceeded"
    max_iter: int = 500
    #: the barrier parameter's update ("adaptive" or "monotone")
    mu_strategy: str = "adaptive"
    #: the Hessian approximation where the terms prefer one (the sampled loop, whose exact Hessian costs
    #: more to build than its few iterations save; the elastic problem always uses the exact one)
    cheap_hessian: str = "limited-memory"

    def options(self, cheap_hessian: bool) -> dict[str, Any]:
        """The ``nlpsol`` options dict; ``cheap_hessian`` asks for :attr:`cheap_hessian` instead of the exact Hessian."""
        opts: dict[str, Any] = {
            "ipopt.print_level": self.print_level,
            "ipopt.sb": self.suppress_banner,
            "print_time": self.print_time,
            "ipopt.tol": self.tol,
            "ipopt.acceptable_tol": self.acceptable_tol,
            "ipopt.max_iter": self.max_iter,
            "ipopt.mu_strategy": self.mu_strategy,
        }
        if cheap_hessian:
            opts["ipopt.hessian_approximation"] = self.cheap_hessian
        return opts


#: the tuner's IPOPT options
DEFAULT_SETTINGS = IpoptSettings()
