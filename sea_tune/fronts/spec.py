"""The settings of a front: :class:`FrontSpec`, everything but the problem, controllers, axes and number of points.

The method and schedule the fields choose are described in :mod:`sea_tune.fronts`
and planned by :mod:`sea_tune.fronts.plan`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from .. import _validate as v
from ..errors import ParameterError

#: the ways a front is swept: epsilon-constraint over the tuner's bounds, or weighted sums (for comparison)
METHODS = ("epsilon", "weighted")


@dataclass(frozen=True)
class FrontSpec:
    """Everything about a front but the problem, the controllers, the axes and the number of points.

    Parameters
    ----------
    method : {"epsilon", "weighted"}
        Epsilon-constraint over the tuner's bounds (default), or weighted sums
        of impedance and the noise penalty (``tune.noise_weight``), for comparison.
    x_range : (float, float), optional
        Range of the swept bound, in its metric's unit, for a metric the tuner
        bounds directly. Default: ``bandwidth_hz`` 0.5 to 1.5 times the
        target; ``peak_db`` and ``tracking_error`` from half the reference
        design's value to the value with the bound lifted; ``delay_margin_ms``
        from the lifted value to twice it; ``overshoot_pct`` and ``settling_time_ms`` from
        0.6 times the lifted value to it. ``noise_rms`` runs between its anchors.
    weights : (float, float)
        Weighted sum: the range of ``noise_weight`` (log-spaced).
    quiet_weight : float
        ``noise_weight`` of the quiet anchor of a noise front.
    chains : int
        Number of warm-started chains the points are cut into. Fixed whatever
        the executor, so that the front does not depend on it.
    warm_multistart : int
        ``tune.multistart`` of a warm-started point (a chain's first point and
        the anchors use the spec's).
    repair_rounds : int
        Rounds of re-solving each point that a tighter point beats, from the
        best such point (0: none).
    vary_seed : bool
        Point ``k`` draws its random starts with ``seed + k``, so that the
        sweep tries more starts than one solve does and the repairs pass the
        best design found on to every looser bound.
    """

    method: str = "epsilon"
    x_range: tuple[float, float] | None = None
    weights: tuple[float, float] = (1e-2, 1e3)
    quiet_weight: float = 1e3
    chains: int = 4
    warm_multistart: int = 1
    repair_rounds: int = 2
    vary_seed: bool = True

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ParameterError(f"front method must be one of {', '.join(METHODS)}, got {self.method!r}")
        if self.x_range is not None:
            lo, hi = (v.real("x_range", x) for x in _pair("x_range", self.x_range))
            if not lo < hi:
                raise ParameterError(f"x_range must be (low, high) with low < high, got {list(self.x_range)!r}")
            object.__setattr__(self, "x_range", (lo, hi))
        lo, hi = (v.positive("weights", x, limit="weight") for x in _pair("weights", self.weights))
        if not lo < hi:
            raise ParameterError(f"weights must be (low, high) with 0 < low < high, got {list(self.weights)!r}")
        object.__setattr__(self, "weights", (lo, hi))
        object.__setattr__(self, "quiet_weight", v.positive("quiet_weight", self.quiet_weight, limit="weight"))
        for name, lim in (("chains", 1000), ("warm_multistart", v.LIMITS["multistart"].high)):
            val = getattr(self, name)
            if isinstance(val, bool) or not isinstance(val, int) or not 1 <= val <= lim:
                raise ParameterError(f"{name} must be a whole number from 1 to {lim:g}, got {val!r}")
        if isinstance(self.repair_rounds, bool) or not isinstance(self.repair_rounds, int) or not 0 <= self.repair_rounds <= 100:
            raise ParameterError(f"repair_rounds must be a whole number from 0 to 100, got {self.repair_rounds!r}")
        if not isinstance(self.vary_seed, bool):
            raise ParameterError(f"vary_seed must be true or false, got {self.vary_seed!r}")

    def to_dict(self) -> dict[str, Any]:
        return {"method": self.method, "x_range": None if self.x_range is None else list(self.x_range),
                "weights": list(self.weights), "quiet_weight": self.quiet_weight, "chains": self.chains,
                "warm_multistart": self.warm_multistart, "repair_rounds": self.repair_rounds, "vary_seed": self.vary_seed}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> FrontSpec:
        return cls(**{k: tuple(x) if isinstance(x, list) else x for k, x in d.items()})


def _pair(name: str, x: Any) -> tuple[Any, Any]:
    if isinstance(x, (str, bytes)) or not isinstance(x, Sequence) or len(x) != 2:
        raise ParameterError(f"{name} must be a pair (low, high), got {x!r}")
    return x[0], x[1]

