"""The posed tuning problem: a spec resolved against a problem, as constraints on the loop's responses.

:func:`resolve` fills every default of a :class:`~sea_tune.tuning.spec.TuneSpec`
from the problem and its reference design, and poses each requirement with
one builder of :data:`CONSTRAINT_BUILDERS` (the constraints themselves are
:mod:`sea_tune.tuning.constraints`). The backends solve the resulting frozen
:class:`Resolved` problem, with the :class:`RunOptions` of one solve (warm
start, split starts, carried cuts), and :mod:`sea_tune.tuning.loop` verifies
their answers.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, TypeVar

import numpy as np

from ..analysis.metrics import (
    linear_band_nodes,
    log_band_nodes,
    max_band_nodes,
    peak_from_damping,
    peak_gain,
    peak_numeric,
    resonance_peak_db,
    resonance_peak_db_numeric,
)
from ..design.reference import reference_design, worst_re_z
from ..design.rules import closed_loop
from ..errors import ParameterError, UnattainableTargetError
from ..model.controllers import Addon, Controller
from ..model.gains import AddonGains, Gains
from ..model.problem import Problem
from ..units import TWO_PI
from .constraints import Constraint, ConstraintKind, x_polys
from .scenarios import PASSIVITY_FRACTION, STABILITY_DELTA, Scenario, robustness_of, scenarios_of
from .spec import ALPHA_KEYS, TuneSpec, check_free, default_bounds
from .step_targets import reference_misses, step_constraints
from .tolerances import TOLERANCES

REF_RTOL = TOLERANCES.reference
REF_TOL_DB = TOLERANCES.reference_db
SENSOR_WORDS = {"torque": "torque", "motor_velocity": "motor-velocity", "output_acceleration": "output-acceleration"}
T = TypeVar("T")


@dataclass(frozen=True)
class Resolved:
    """A spec with every default filled in from the problem and reference design (frozen: one solve's
    choices that are not the problem, such as a warm start, are its :class:`RunOptions`)."""

    controller: Controller
    problem: Problem
    spec: TuneSpec
    free: list[str]
    fixed: dict[str, float]
    #: the reference design's free gains, clipped into their bounds
    start: dict[str, float]
    bounds: dict[str, tuple[float, float]]
    constraints: list[Constraint]
    omega0: float
    reference_gains: Gains
    reference_source: str
    noise_ref: dict[str, tuple[float, float]]
    objective_hz: np.ndarray
    grid_hz: np.ndarray
    scenarios: list[Scenario] = field(default_factory=list)
    #: the design of the torque-transfer budgets (tracking curve); the reference unless only an add-on moves
    tracking_gains: Gains | None = None
    #: weights of ``objective_hz`` (sum 1): the mean over log-frequency, :func:`~sea_tune.analysis.metrics.log_band_nodes`
    objective_w: np.ndarray | None = None
    #: nodes (Hz) and weights of the noise penalty's mean over log-frequency
    penalty_hz: np.ndarray | None = None
    penalty_w: np.ndarray | None = None
    #: nodes (Hz) and weights of the mean over the noise band of ``noise_rms`` (:func:`~sea_tune.analysis.metrics.linear_band_nodes`)
    rms_hz: np.ndarray | None = None
    rms_w: np.ndarray | None = None
    #: the relative model error the scenarios span (0: nominal; :func:`~sea_tune.tuning.scenarios.robustness_of`)
    robustness: float = 0.0
    #: Re Z >= this on the certified band in every scenario (N m s/rad; 0 unless robust)
    passivity_floor: float = 0.0
    #: every scenario's spectral radius <= 1 - this (0: stable only)
    stability_delta: float = 0.0
    #: the gains rounded to float32 must hold too (stable and passive in every scenario)
    float32: bool = False

    @property
    def model(self) -> str:
        """``"ideal"`` or ``"implementation"``: the problem's model, on which every constraint is posed."""
        return self.problem.model


@dataclass(frozen=True)
class RunOptions:
    """What one solve of a :class:`Resolved` problem starts from, beside the problem itself.

    Attributes
    ----------
    start : dict or None
        Every free gain's start, a warm start (a neighbouring solution, clipped
        into the bounds); None starts from :attr:`Resolved.start`, the reference.
    start_part : (int, int) or None
        ``(k, m)``: solve from every m-th start point only, from the k-th (one
        part of a split multi-start).
    warm_cuts : dict
        Grid cuts the warm start's own solve needed (Hz, by constraint), added
        to the initial grids.
    """

    start: Mapping[str, float] | None = None
    start_part: tuple[int, int] | None = None
    warm_cuts: Mapping[str, np.ndarray] = field(default_factory=dict)

    @property
    def warm_started(self) -> bool:
        """The first start is a warm start, not the reference design."""
        return self.start is not None


#: a solve from the reference design, with every start and no carried cuts
RUN_DEFAULTS = RunOptions()


def by_model(r: Resolved, ideal: T, implementation: T) -> T:
    """``ideal`` or ``implementation``, for the model ``r`` is posed on.

    The one place the tuner asks which model a problem is on: the two pose
    the same constraints in different mathematics (polynomials in ``x = w^2``
    decided by Sturm sequences, against products of entire functions of
    ``w T`` proved by ball arithmetic), so the NLP's terms and the
    verification each come in two kinds, and both are chosen here.
    """
    return ideal if r.model == "ideal" else implementation  # the tuner's one question about the model (see above)


@dataclass(frozen=True)
class _Posing:
    """What every constraint builder reads: the problem, the spec, the reference designs and the bands."""

    problem: Problem
    controller: Controller
    spec: TuneSpec
    #: posed on the implementation model's sampled loop
    sampled: bool
    #: the top of the bands (Hz): the sampled loop's responses hold below the Nyquist frequency
    top: float
    #: the reference design's loop (the noise budgets), and the design of the torque-transfer budgets
    ref_cl: Any
    h_ref: Any
    ref_gains: Gains
    #: the bandwidth target: a frequency (an equality) or a window (Hz)
    bw: float | tuple[float, float]
    lo_bw: float
    hi_bw: float
    bw_words: str
    scenarios: list[Scenario]
    robustness: float = 0.0
    #: Re Z >= this on the certified band in every scenario, N m s/rad
    passivity_floor: float = 0.0
    #: the reference misses a step target: its noise peaks and its |Z| set no default budget (:func:`.step_targets.reference_misses`)
    lift_reference: bool = False

    @property
    def below(self) -> str:
        """The band's top in words, on the sampled loop."""
        return "" if not self.sampled else f" below {self.top / (1 - 1e-6):g} Hz"

    @property
    def where(self) -> str:
        """The scenarios a stability-type requirement holds in, in words."""
        scen = self.scenarios
        if self.robustness > 0:
            return (f" in {len(scen)} scenarios (the nominal plant and every corner of +-{100 * self.robustness:g} % inertia, "
                    f"damping and stiffness, each with the problem's delay and one more sample)")
        return "" if len(scen) == 1 else f" in {len(scen)} scenarios ({'; '.join(x.name for x in scen)})"


def _bandwidth(ps: _Posing) -> list[Constraint]:
    cons = []
    if not isinstance(ps.bw, tuple):
        cons.append(Constraint(ConstraintKind.BANDWIDTH_EQ, ps.bw_words, "h2n", "h2d", 0.5, ">=", ps.bw, ps.bw))
    if ps.hi_bw >= ps.top:
        raise ParameterError(f"tune.bandwidth_hz = {ps.bw!r} is not below the Nyquist frequency {ps.top:g} Hz of the implementation; lower it")
    cons.append(Constraint(ConstraintKind.BANDWIDTH_LOW, ps.bw_words + " (|H| >= |H(0)|/sqrt 2 below it)", "h2n", "h2d", 0.5, ">=", 0.0, ps.lo_bw))
    cons.append(Constraint(ConstraintKind.BANDWIDTH_HIGH, ps.bw_words + " (|H| < |H(0)|/sqrt 2 above it)", "h2n", "h2d", 0.5, "<=", ps.hi_bw, ps.hi_bw))
    return cons


def _resonance_peak(ps: _Posing) -> list[Constraint]:
    spec = ps.spec
    if spec.damping_ratio is not None:
        peak_db = peak_from_damping(spec.damping_ratio)
    elif spec.resonance_peak_db is not None:
        peak_db = spec.resonance_peak_db
    elif ps.sampled:
        peak_db = resonance_peak_db_numeric(ps.h_ref.H, ps.top) + REF_TOL_DB
    else:
        peak_db = resonance_peak_db(ps.h_ref.H) + REF_TOL_DB
    return [Constraint(ConstraintKind.RESONANCE_PEAK, f"resonance peak <= {peak_db:.4g} dB{ps.below}", "h2n", "h2d",
                       10 ** (peak_db / 10), "<=", 0.0, ps.top)]


def _noise_budgets(ps: _Posing) -> list[Constraint]:
    """One ASD budget per sensor: the spec's, else the reference's peak (a sensor it does not feed back sets none;
    none either where the reference misses a step target of the spec)."""
    cons = []
    budgets = dict(ps.spec.noise_asd_max or {})
    for s in ps.controller.sensors:
        sigma = ps.problem.sensors.sigma(s)
        pk, _ = peak_numeric(ps.ref_cl.T[s], ps.top) if ps.sampled else peak_gain(ps.ref_cl.T[s])
        if s not in budgets and pk > 0 and not ps.lift_reference:
            budgets[s] = pk * sigma * (1 + REF_RTOL)
        if s in budgets:
            b = budgets[s]
            cons.append(Constraint(ConstraintKind.NOISE, f"{SENSOR_WORDS[s]}-noise ASD <= {b:.4g} N m{ps.below}", f"t2_{s}", "td2",
                                   (b / sigma) ** 2, "<=", 0.0, ps.top, sensor=s))
    extra = sorted(set(budgets) - set(ps.controller.sensors))
    if extra:
        raise ParameterError(f"tune.noise_asd_max: {ps.controller.name} does not use sensor(s) {extra}; it uses {list(ps.controller.sensors)}")
    return cons


def _noise_rms(ps: _Posing) -> list[Constraint]:
    if ps.spec.noise_rms_max is None:
        return []
    band = ps.problem.analysis.noise_band_hz
    return [Constraint(ConstraintKind.NOISE_RMS, f"total noise RMS <= {ps.spec.noise_rms_max:.4g} N m (white sensor noise on "
                       f"{band[0]:g}-{band[1]:g} Hz)", "", "", ps.spec.noise_rms_max ** 2, "<=", band[0], band[1])]


def _tracking(ps: _Posing) -> list[Constraint]:
    t, band = ps.spec.tracking_error_max, ps.spec.tracking_band_hz
    if t == "reference":
        whose = "the inner loop's alone" if ps.h_ref is not ps.ref_cl else "the reference's"
        words = f"tracking error |1 - H| no larger than {whose} up to {band:g} Hz"
        if ps.sampled:
            extra_a, extra_b = "ref_e2d", "ref_e2n"
        else:
            rp = x_polys(ps.controller.closed_loop(ps.problem.plant, ps.ref_gains, exact=True), ps.controller.sensors)
            extra_a, extra_b = tuple(rp["e2d"]), tuple(rp["e2n"])
        return [Constraint(ConstraintKind.TRACKING, words, "e2n", "e2d", (1 + REF_RTOL) ** 2, "<=", 0.0, band, extra_a=extra_a, extra_b=extra_b)]
    if t is not None:
        return [Constraint(ConstraintKind.TRACKING, f"tracking error |1 - H| <= {t:g} up to {band:g} Hz", "e2n", "e2d", float(t) ** 2, "<=", 0.0, band)]
    return []


def _impedance_excess(ps: _Posing) -> list[Constraint]:
    """|Z| <= 10^(e/20) |Z_reference| on the impedance band: ``tune.impedance_excess_db``, by default 0 dB in a robust
    solve and none in a nominal one (whose optima it must not move), nor where the reference misses a step target
    (damping the step raises |Z|); ``false``: none."""
    default = 0.0 if ps.robustness > 0 and not ps.lift_reference else False
    e = ps.spec.impedance_excess_db if ps.spec.impedance_excess_db is not None else default
    if e is False:
        return []
    # the default is a budget from the reference, with its slack (as the peak's and the noise's): the reference meets it
    slack = (1 + REF_RTOL) ** 2 if ps.spec.impedance_excess_db is None else 1.0
    lo, hi = ps.spec.impedance_band_hz or ps.problem.analysis.impedance_band_hz
    hi = min(hi, ps.top)
    if ps.sampled:
        extra_a, extra_b = "ref_zd2", "ref_zn2"
    else:
        rp = x_polys(ps.controller.closed_loop(ps.problem.plant, ps.ref_gains, exact=True), ps.controller.sensors)
        extra_a, extra_b = tuple(rp["zd2"]), tuple(rp["zn2"])
    words = f"|Z| at most {e:g} dB above the reference's on {lo:g}-{hi:g} Hz, tune.impedance_excess_db"
    return [Constraint(ConstraintKind.IMPEDANCE_EXCESS, words, "zn2", "zd2", 10 ** (e / 10) * slack, "<=", lo, hi,
                       extra_a=extra_a, extra_b=extra_b)]


def _passivity(ps: _Posing) -> list[Constraint]:
    if not ps.spec.passive:
        return []
    if ps.sampled:
        fp = ps.problem.implementation.passivity_hz
        m = ps.passivity_floor
        return [Constraint(ConstraintKind.PASSIVITY, f"passive apparent impedance (Re Z >= {m:.3g} on 0-{fp:g} Hz){ps.where}", "zr", "zd2",
                           m, ">=", 0.0, fp)]
    return [Constraint(ConstraintKind.PASSIVITY, f"passive apparent impedance (Re Z >= 0 at all frequencies){ps.where}", "zr", "zd2",
                       0.0, ">=", 0.0, math.inf)]


def _passivity_margin(ps: _Posing) -> list[Constraint]:
    spec = ps.spec
    if spec.passivity_margin <= 0:
        return []
    lo, hi = spec.margin_band_hz
    if hi >= ps.top:
        raise ParameterError(f"tune.margin_band_hz {list(spec.margin_band_hz)!r} must end below the Nyquist frequency {ps.top:g} Hz")
    return [Constraint(ConstraintKind.PASSIVITY_MARGIN, f"Re Z >= {spec.passivity_margin:g} N m s/rad over {lo:g}-{hi:g} Hz{ps.where}",
                       "zr", "zd2", spec.passivity_margin, ">=", lo, hi)]


def _delay_margin(ps: _Posing) -> list[Constraint]:
    """No constraint: the delay margin is checked on the sampled loop (:mod:`~sea_tune.tuning.verify_sampled`); refused on the ideal one."""
    if ps.spec.delay_margin_ms is not None and not ps.sampled:
        raise ParameterError("tune.delay_margin_ms needs the implementation model: add an [implementation] table, or drop --ideal")
    return []


def _step(ps: _Posing) -> list[Constraint]:
    """The step-response targets on the nominal sampled loop, their time grids from the reference's step (:mod:`.step_targets`)."""
    return step_constraints(ps.spec, ps.problem, ps.ref_cl, ps.sampled)


#: every requirement's builder, in the order of the constraints (and of their input errors)
CONSTRAINT_BUILDERS: tuple[Callable[[_Posing], list[Constraint]], ...] = (
    _bandwidth, _resonance_peak, _noise_budgets, _noise_rms, _tracking, _impedance_excess, _passivity, _passivity_margin, _delay_margin, _step,
)


def resolve(problem: Problem, controller: Controller, spec: TuneSpec) -> Resolved:
    """Fill every default of ``spec`` from ``problem`` and the reference design, on the problem's model.

    On the implementation model every target is posed on the sampled loop:
    bands end below the Nyquist frequency, passivity holds on the certified
    band ``[0, f_p]``, and passivity and stability must hold in every
    scenario (by default the problem's delay and one more sample).
    """
    sampled = problem.implementation is not None
    target = spec.bandwidth_hz if spec.bandwidth_hz is not None else problem.target.bandwidth_hz
    ref_target = math.sqrt(target[0] * target[1]) if isinstance(target, tuple) else target
    scen = scenarios_of(problem, spec)
    ref_gains, ref_src = reference_design(controller, problem, ref_target if spec.budgets == "reference" else None,
                                          [sc.problem for sc in scen[1:]])
    ref_cl = closed_loop(controller, problem, ref_gains)
    ref_bw = _reference_bandwidth(ref_cl, controller, problem, ref_src)
    flat_ref = ref_gains.as_dict()
    free, ref_src = _free_gains(controller, spec, flat_ref, ref_src)
    bounds = {n: spec.bounds.get(n, default_bounds(n, flat_ref[n])) for n in free}
    start = {n: min(max(flat_ref[n], bounds[n][0]), bounds[n][1]) for n in free}
    fixed = {k: x for k, x in flat_ref.items() if k not in free}
    top = problem.implementation.nyquist_hz * (1 - 1e-6) if sampled else math.inf
    h_ref_gains, h_ref, bw = _torque_budget_design(problem, controller, spec, free, ref_gains, ref_cl, ref_bw, target, top)
    lo_bw, hi_bw, bw_words, omega0 = _bandwidth_window(bw, spec.bandwidth_rtol)
    rob = robustness_of(problem, spec)
    floor = _passivity_floor(controller, scen, ref_gains) if rob > 0 and spec.passive else 0.0
    if missed := reference_misses(spec, ref_cl):
        ref_src += (f"; it misses the step target ({'; '.join(missed)}), so its noise peaks and its |Z| set no "
                    "budget (bound them with tune.noise_asd_max and tune.impedance_excess_db)")
    ps = _Posing(problem, controller, spec, sampled, top, ref_cl, h_ref, ref_gains, bw, lo_bw, hi_bw, bw_words, scen, rob, floor,
                 bool(missed))
    cons = [c for build in CONSTRAINT_BUILDERS for c in build(ps)]

    f0 = omega0 / TWO_PI
    pen_hz, pen_w = log_band_nodes((f0 * 1e-3, min(f0 * 100, top)))
    noise_ref = {s: _reference_noise(ps, s, pen_hz, pen_w) for s in controller.sensors}
    rms_hz, rms_w = linear_band_nodes(problem.analysis.noise_band_hz) if spec.noise_rms_max is not None else (None, None)
    hi_grid = math.log10(f0) + 2 if not sampled else min(math.log10(f0) + 2, math.log10(top))
    grid = np.logspace(math.log10(f0) - 3, hi_grid, 5 * spec.grid_per_decade + 1)
    obj, obj_w = log_band_nodes(spec.impedance_band_hz or problem.analysis.impedance_band_hz)
    return Resolved(controller, problem, spec, free, fixed, start, bounds, cons, omega0, ref_gains, ref_src, noise_ref, obj, grid, scen,
                    h_ref_gains, obj_w, pen_hz, pen_w, rms_hz, rms_w, rob, floor, STABILITY_DELTA if rob > 0 else 0.0, rob > 0)


def _passivity_floor(controller: Controller, scen: list[Scenario], ref_gains: Gains) -> float:
    """The robust passivity margin, N m s/rad: :data:`~sea_tune.tuning.scenarios.PASSIVITY_FRACTION` of the
    reference's smallest Re Z on the certified band over every scenario (a dense float grid), or 0 where the
    reference itself is not passive in some scenario."""
    return PASSIVITY_FRACTION * max(0.0, worst_re_z(controller, [sc.problem for sc in scen], ref_gains))


def _reference_bandwidth(ref_cl: Any, controller: Controller, problem: Problem, ref_src: str) -> float:
    """The reference design's bandwidth (Hz); it must have one, since it sets the default budgets."""
    ref_bw = ref_cl.bandwidth_hz()
    if not (math.isfinite(ref_bw) and ref_bw > 0):
        why = "is unstable" if math.isnan(ref_bw) else "has no -3 dB crossing below the Nyquist frequency"
        raise UnattainableTargetError(
            f"the reference design for {controller.name} ({ref_src}) {why} on the {problem.model} model, so it sets no "
            "budgets; give tune.bandwidth_hz, tune.resonance_peak_db, tune.noise_asd_max and tune.tracking_error_max "
            "yourself, or retune the problem's targets"
        )
    return ref_bw


def _free_gains(controller: Controller, spec: TuneSpec, flat_ref: Mapping[str, float], ref_src: str) -> tuple[list[str], str]:
    """The free gains (the spec's, or by default every tunable gain > 0 in the reference), checked, and the
    reference's source with the held gains named."""
    if spec.free is not None:
        free = list(spec.free)
    else:  # by default, gains <= 0 in the reference (a PI instead of a PID) stay there: log-space needs > 0
        free = [n for n in controller.tunable if flat_ref[n] > 0 or n in ALPHA_KEYS]
        held = [n for n in controller.tunable if n not in free]
        if held:
            ref_src += f"; {', '.join(held)} held at {', '.join(f'{flat_ref[n]:g}' for n in held)} (not positive, so not tuned)"
        if not free:
            raise ParameterError(f"{controller.name}: no tunable gain is positive in the reference design; name tune.free explicitly")
    check_free(controller, free, flat_ref)
    unknown_b = sorted(set(spec.bounds) - set(free))
    if unknown_b:
        raise ParameterError(f"tune.bounds names {unknown_b}, which are not free; free gains are {free}")
    return free, ref_src


def _torque_budget_design(problem: Problem, controller: Controller, spec: TuneSpec, free: list[str], ref_gains: Gains, ref_cl: Any,
                          ref_bw: float, target: float | tuple[float, float], top: float) -> tuple[Gains, Any, float | tuple[float, float]]:
    """The design the torque-transfer budgets (bandwidth, peak, tracking) come from, its loop, and the bandwidth target."""
    addon_only = isinstance(controller, Addon) and set(free) <= set(ALPHA_KEYS) | {"filter_hz", "inner_filter_hz"}
    if addon_only and problem.implementation is not None:
        # only the add-on moves, and on the sampled loop it moves H a little (the DOB's nominal model no
        # longer cancels exactly): the torque-transfer budgets (peak, tracking) are the inner loop's alone
        # (alpha = 0), the noise budgets stay the reference's, and the bandwidth is no target (a wide
        # window, half to twice the inner loop's, only keeps the loop in range)
        h_ref_gains = AddonGains(inner=ref_gains.inner, alpha=0.0, filter_hz=ref_gains.filter_hz)
        h_ref = closed_loop(controller, problem, h_ref_gains)
        if _misses_torque_budgets(ref_cl, h_ref, spec.tracking_band_hz, top):
            # the reference (the start) must meet the default budgets: where its alpha raises the peak or the
            # tracking error above the inner loop's, the budgets are the reference's own
            h_ref_gains, h_ref = ref_gains, ref_cl
        h_bw = h_ref.bandwidth_hz()
        if spec.bandwidth_hz is None and math.isfinite(h_bw) and h_bw > 0:
            return h_ref_gains, h_ref, (h_bw * 0.5, min(h_bw * 2.0, top * 0.99))
        if spec.bandwidth_hz is None:
            return h_ref_gains, h_ref, (ref_bw * 0.5, min(ref_bw * 2.0, top * 0.99))
        return h_ref_gains, h_ref, target
    if spec.bandwidth_hz is None and addon_only:
        # only the add-on moves, and it leaves H alone: the target is the inner loop's own bandwidth
        return ref_gains, ref_cl, ref_bw
    return ref_gains, ref_cl, target


def _misses_torque_budgets(ref_cl: Any, inner_cl: Any, tracking_hz: float, top: float) -> bool:
    """Whether the reference's peak or tracking error exceeds the inner loop's alone (half the budget's tolerance, on
    a dense grid up to ``tracking_hz``): then the inner loop's budgets would exclude the reference itself."""
    if resonance_peak_db_numeric(ref_cl.H, top) > resonance_peak_db_numeric(inner_cl.H, top) + 0.5 * REF_TOL_DB:
        return True
    w = TWO_PI * np.geomspace(1e-4 * tracking_hz, tracking_hz, 400)
    return bool(np.any(np.abs(1 - ref_cl.H(w)) > (1 + 0.5 * REF_RTOL) * np.abs(1 - inner_cl.H(w))))


def _bandwidth_window(bw: float | tuple[float, float], rtol: float) -> tuple[float, float, str, float]:
    """``(low, high, words, omega0)``: the bandwidth window (Hz), in words, and its centre (rad/s)."""
    if isinstance(bw, tuple):
        lo_bw, hi_bw = bw
        return lo_bw, hi_bw, f"bandwidth in [{lo_bw:g}, {hi_bw:g}] Hz", TWO_PI * math.sqrt(lo_bw * hi_bw)
    return bw * (1 - rtol), bw * (1 + rtol), f"bandwidth {bw:g} Hz", TWO_PI * bw


def _reference_noise(ps: _Posing, s: str, pen_hz: np.ndarray, pen_w: np.ndarray) -> tuple[float, float]:
    """``(sigma, mean PSD)`` of one sensor's noise through the reference loop, on the penalty's nodes."""
    sigma = ps.problem.sensors.sigma(s)
    return sigma, float(np.sum(pen_w * (ps.ref_cl.T[s].mag(TWO_PI * pen_hz) * sigma) ** 2))


def initial_grids(r: Resolved, opts: RunOptions | None = None) -> dict[str, np.ndarray]:
    """Each banded constraint's grid: the common grid inside its band, plus the band's ends (and, with
    ``opts``, its warm cuts inside the band; None gives the plain grids); a step target's, its times (s)."""
    out = {}
    for c in r.constraints:
        if c.timed:  # a step target's grid is in time (s): its initial times and its warm cuts
            cuts = opts.warm_cuts.get(c.name, []) if opts is not None else []
            out[c.name] = np.unique(np.concatenate([np.asarray(c.times_s, float), np.asarray(cuts, float)]))
            continue
        if c.point or c.integral:
            continue
        g = r.grid_hz[(r.grid_hz >= c.lo_hz) & (r.grid_hz <= c.hi_hz)]
        ends = [x for x in (c.lo_hz, c.hi_hz) if 0 < x < math.inf]
        cuts = np.asarray(opts.warm_cuts.get(c.name, []) if opts is not None else [], float)
        cuts = cuts[(cuts > c.lo_hz) & (cuts <= c.hi_hz)]
        out[c.name] = np.unique(np.concatenate([g, ends, cuts]))
    return out


def gains_at(r: Resolved, values: Mapping[str, float]) -> Gains:
    """Gains from free values (clipped into their bounds: IPOPT may step 1e-8 outside) and the fixed ones."""
    flat = dict(r.fixed)
    flat.update({k: min(max(float(x), r.bounds[k][0]), r.bounds[k][1]) for k, x in values.items()})
    return r.controller.gains_from_dict(flat)


def max_nodes(r: Resolved) -> np.ndarray:
    """The nodes (Hz) of ``tune.objective = "max_db"`` (:func:`~sea_tune.analysis.metrics.max_band_nodes`)."""
    return max_band_nodes(r.objective_hz, r.spec.impedance_band_hz or r.problem.analysis.impedance_band_hz)


def objective_parts(r: Resolved, gains: Gains) -> dict[str, float]:
    """The objective's parts at ``gains`` on the problem's model (floating point).

    ``impedance_db`` is the mean of 20 log10 |Z| over log-frequency on the
    impedance band (the report's ``impedance_db_mean`` on the same band), or
    with ``tune.objective = "max_db"`` ``impedance_db_max``, its largest value
    on :func:`max_nodes`; ``noise_penalty`` is ``noise_weight`` times the sum
    over sensors of their mean noise PSD relative to the reference's (0
    without a weight).
    """
    cl = closed_loop(r.controller, r.problem, gains)
    if r.spec.objective == "max_db":
        parts = {"impedance_db_max": float(np.max(20 * np.log10(cl.Z.mag(TWO_PI * max_nodes(r))))), "noise_penalty": 0.0}
    else:
        parts = {"impedance_db": float(np.sum(r.objective_w * 20 * np.log10(cl.Z.mag(TWO_PI * r.objective_hz)))), "noise_penalty": 0.0}
    if r.spec.noise_weight > 0:
        pen = sum(float(np.sum(r.penalty_w * (cl.T[s].mag(TWO_PI * r.penalty_hz) * sigma) ** 2)) / ref for s, (sigma, ref) in r.noise_ref.items())
        parts["noise_penalty"] = r.spec.noise_weight * pen
    return parts


def objective_value(r: Resolved, gains: Gains) -> float:
    """The objective at ``gains``: the sum of :func:`objective_parts`."""
    return float(sum(objective_parts(r, gains).values()))
