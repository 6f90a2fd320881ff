"""The paper's analytic tuning rules, apart from the control laws they tune.

Each base controller has one rule (:data:`RULES`) that maps a problem's
targets (bandwidth, damping ratio) to gains; an add-on takes its inner
controller's rule and the exact marginally passive alpha
(:func:`sea_tune.analysis.alpha.alpha_max`), unless the problem fixes alpha.

References
----------
.. [1] W. Rampeltshammer et al., "Evaluation and comparison of SEA torque
   controllers in a unified framework" (``shared/paper``), Sections 2-3.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

from ..analysis.alpha import alpha_max, alpha_max_sampled
from ..analysis.loops import Loop, build_closed_loop
from ..analysis.sampled import SampledLoop
from ..analysis.search import brentq
from ..errors import ParameterError, UnattainableTargetError
from ..model.controllers import Addon, Controller, get_controller
from ..model.gains import AddonGains, FSFmGains, Gains, MRACGains, TorqueFeedbackGains
from ..model.plant import Plant
from ..model.problem import AddonSpec, Problem
from ..units import TWO_PI

__all__ = ["RULES", "addon_alpha", "addon_spec", "analytic_gains", "base_controller", "closed_loop", "damping_key", "omega_d_fsf", "omega_d_pd"]


def omega_d_fsf(omega_bw: float, zeta_d: float) -> float:
    """Target frequency of a 2nd-order loop with bandwidth ``omega_bw`` (rad/s), paper Eq. (omega_fs)."""
    z2 = 2.0 * zeta_d * zeta_d
    return omega_bw / math.sqrt(1.0 - z2 + math.sqrt(1.0 + (z2 - 1.0) ** 2))


def omega_d_pd(omega_bw: float, zeta_d: float, plant: Plant) -> float:
    """Damping-corrected target frequency of PD, solving the implicit Eq. (delta) for omega_d.

    PD's closed loop is ``(w^2 + 2 zeta delta w s)/(s^2 + 2 zeta w s + w^2)`` with
    ``delta = 1 - zeta_n w_n / (zeta_d w)`` (NOTES typo 4: omega_c means omega_d).
    The bandwidth of this loop increases monotonically with w, so the root is
    bracketed between ``delta = 0`` and a large multiple of ``omega_bw``.
    """
    sigma_n = plant.zeta_n * plant.omega_n

    def rhs(w: float) -> float:
        delta = 1.0 - sigma_n / (zeta_d * w)
        c = 2.0 * zeta_d**2 * (1.0 - 2.0 * delta**2)
        return omega_bw / math.sqrt(1.0 - c + math.sqrt(1.0 + (c - 1.0) ** 2))

    lo, hi = sigma_n / zeta_d, 100.0 * omega_bw
    f_lo, f_hi = lo - rhs(lo), hi - rhs(hi)
    if not (f_lo < 0.0 < f_hi):
        raise UnattainableTargetError(
            f"target.bandwidth_hz = {omega_bw / TWO_PI:g} cannot be met by PD with "
            f"damping_ratio_pd = {zeta_d:g}: its damping correction needs omega_d > "
            f"zeta_n*omega_n/zeta_d = {lo:g} rad/s; raise bandwidth_hz"
        )
    return brentq(lambda w: w - rhs(w), lo, hi, xtol=1e-14, rtol=1e-15)


def base_controller(controller: Controller) -> Controller:
    """The innermost controller of an add-on chain (the controller itself otherwise)."""
    while isinstance(controller, Addon):
        controller = controller.inner
    return controller


def damping_key(controller: Controller) -> str:
    """The :class:`~sea_tune.model.problem.Target` field with this controller's damping ratio."""
    return "damping_ratio_pd" if base_controller(controller).name == "pd" else "damping_ratio"


def addon_spec(addon: Addon, problem: Problem) -> AddonSpec:
    """The problem's table for this add-on (``[dob]`` or ``[af]``)."""
    return getattr(problem, addon.kind)


def _targets(problem: Problem, key: str) -> tuple[float, float]:
    t = problem.target
    return TWO_PI * t.bandwidth_hz, getattr(t, key)


def _fsf_gains(plant: Plant, wd: float, zeta: float, cls: type[Gains]) -> Gains:
    wn2 = plant.omega_n**2
    kd = 2.0 * (zeta * wd - plant.zeta_n * plant.omega_n) / wn2
    if cls is FSFmGains:
        kd *= plant.stiffness  # K_D^fm = 2 j_m (zeta_d w_d - zeta_n w_n) = k K_D^ft
    return cls(KP=wd * wd / wn2 - 1.0, KD=kd)  # type: ignore[call-arg]


def _fsft(problem: Problem) -> Gains:
    w_bw, zeta = _targets(problem, "damping_ratio")
    return _fsf_gains(problem.plant, omega_d_fsf(w_bw, zeta), zeta, TorqueFeedbackGains)


def _fsfm(problem: Problem) -> Gains:
    w_bw, zeta = _targets(problem, "damping_ratio")
    return _fsf_gains(problem.plant, omega_d_fsf(w_bw, zeta), zeta, FSFmGains)


def _pd(problem: Problem) -> Gains:
    w_bw, zeta = _targets(problem, "damping_ratio_pd")
    return _fsf_gains(problem.plant, omega_d_pd(w_bw, zeta, problem.plant), zeta, TorqueFeedbackGains)


def _cpid(problem: Problem) -> Gains:
    if problem.cpid is None:
        raise ParameterError(
            "cpid has no analytic tuning rule and the problem has no [cpid] table; "
            "add [cpid] with KPo, KIo, KDo, KPi, KIi, or tune it with `sea-tune solve`"
        )
    return problem.cpid


def _mrac(problem: Problem) -> Gains:
    w_bw, zeta = _targets(problem, "damping_ratio")
    p = problem.plant
    wd, wn2 = omega_d_fsf(w_bw, zeta), p.omega_n**2
    return MRACGains(
        KP=wd * wd / wn2,
        KD=(2.0 * wd - 2.0 * p.zeta_n * p.omega_n) / wn2,
        KC=2.0 * wd * (1.0 - zeta) / wn2,
        reference_hz=wd / TWO_PI,
        reference_damping=zeta,
    )


#: The analytic rule of each base controller (cpid's "rule" is the problem's reference gains).
RULES: dict[str, Callable[[Problem], Gains]] = {"fsft": _fsft, "fsfm": _fsfm, "pd": _pd, "cpid": _cpid, "mrac": _mrac}


def analytic_gains(controller: Controller | str, problem: Problem) -> Gains:
    """The paper's analytic tuning of ``controller`` for ``problem``'s targets.

    An add-on gets its inner controller's tuning and, unless the problem sets
    ``alpha``, the marginally passive alpha for its filter: exact for the ideal
    model, proved on the certified band for the implementation model
    (:func:`~sea_tune.analysis.alpha.alpha_max_sampled`).

    Raises
    ------
    UnattainableTargetError
        The rule cannot meet the target, or an add-on's inner loop is not
        passive (so no alpha >= 0 is).
    """
    ctrl = get_controller(controller) if isinstance(controller, str) else controller
    if not isinstance(ctrl, Addon):
        return RULES[ctrl.name](problem)
    inner = analytic_gains(ctrl.inner, problem)
    spec = addon_spec(ctrl, problem)
    return AddonGains(inner=inner, alpha=addon_alpha(ctrl, problem, inner, spec), filter_hz=spec.filter_hz)


def addon_alpha(addon: Addon, problem: Problem, inner: Gains, spec: AddonSpec, scenarios: Sequence[Problem] = ()) -> float:
    """The add-on's alpha around ``inner``: the problem's, or the marginally passive one on its model (in every scenario).

    ``scenarios`` are further problems (varied plants) whose marginal alpha bounds it too, on the implementation model.
    """
    if spec.alpha is not None:
        return spec.alpha
    # about the model, not the loop type: the continuous loop's marginal alpha is an exact root, the
    # sampled loop's a proved bisection
    if problem.implementation is not None:
        return min(alpha_max_sampled(addon, p, inner, spec.filter_hz, p.implementation)
                   for p in [problem, *[q for q in scenarios if q.implementation is not None]])
    return min(1.0, alpha_max(addon, problem.plant, inner, spec.filter_hz))


def closed_loop(controller: Controller | str, problem: Problem, gains: Gains | None = None, *,
                ideal: bool = False) -> Loop:
    """The loop of ``controller`` on ``problem``'s model: sampled if it has ``[implementation]``.

    Parameters
    ----------
    controller : Controller or str
    problem : Problem
    gains : Gains, optional
        Defaults to the controller's analytic tuning for the problem (:func:`analytic_gains`).
    ideal : bool
        Use the ideal continuous model of the paper's Section 3 whatever the problem says.

    Returns
    -------
    Loop
        A :class:`~sea_tune.analysis.loops.ClosedLoop` (ideal model) or a
        :class:`~sea_tune.analysis.sampled.SampledLoop` (implementation model); consumers
        use only the :class:`~sea_tune.analysis.loops.Loop` interface.
    """
    ctrl = get_controller(controller) if isinstance(controller, str) else controller
    prob = problem.ideal() if ideal else problem
    g = analytic_gains(ctrl, prob) if gains is None else gains
    # the one place that chooses the loop type: the problem says which model it describes
    if prob.implementation is None:
        return build_closed_loop(ctrl, prob, g)
    return SampledLoop(ctrl, prob, g)
