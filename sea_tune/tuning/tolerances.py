"""The one table of the tuner's tolerances, with the reason for each value.

Grid-based backends meet constraints only at grid points, so they impose
them with a small strict margin; the exact check then decides the answer
between grid points, and the cutting-plane loop adds violating frequencies.
The table is its own module (rather than part of :mod:`sea_tune.tuning.loop`)
because :mod:`sea_tune.tuning.formulation`, which the loop imports, needs the
reference slack.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Tolerances:
    """Tolerances of the tuner (all relative unless stated).

    Attributes
    ----------
    grid_strict : float
        NLP: ``cos(phase Z) >= grid_strict`` on the grid, and every magnitude
        bound tightened by this much, so that the exact check can pass.
    socp_strict : float
        The same for the cascaded-PID SOCP polish. Larger, as each step also
        linearises the non-convex side of the bound.
    stability : float
        NLP: each entry of the Routh column of the normalised monic
        characteristic polynomial is at least this.
    reference : float
        "No worse than the reference" allows this slack: twice
        ``grid_strict``, so that the reference design itself is strictly
        feasible on the grid.
    binding : float
        A met constraint with normalised slack below this is reported binding.
    at_bound : float
        A gain within this of a bound, in log-space, is reported at the bound.
    alpha_margin : float
        Convex alpha path: passivity-margin rows are tightened by this
        fraction of the margin, which covers the curvature between grid points.
    alpha_noise : float
        Convex alpha path: noise cones are tightened by this fraction.
    quadrature : float
        NLP: ``noise_rms_max`` squared is tightened by this fraction, which
        covers the error of its fixed quadrature (below 2e-7 on the paper's
        stable designs, either model; verified by the report's adaptive integral).
    step_margin : float
        NLP: the overshoot and settling rows hold this much inside their bounds
        (relative): the torque between the sub-grid's points exceeds them by at
        most ``(w dt)^2 / 8`` of the response, about 3e-4 at 30 Hz with dt =
        0.25 ms, so that a binding optimum would otherwise fail its proof and
        need a cut (a rebuilt NLP). A step target within twice this is binding.
    """

    grid_strict: float = 1e-6
    socp_strict: float = 1e-5
    stability: float = 1e-9
    reference: float = 2e-6
    binding: float = 1e-4
    at_bound: float = 1e-6
    alpha_margin: float = 1e-5
    alpha_noise: float = 1e-7
    quadrature: float = 1e-6
    step_margin: float = 5e-4

    @property
    def reference_db(self) -> float:
        """The reference slack as a resonance-peak allowance, dB."""
        return 20 * math.log10(1 + self.reference)


#: The tolerances every backend and the loop use.
TOLERANCES = Tolerances()
