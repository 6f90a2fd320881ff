"""The posed tuning problem: a spec resolved against a problem, as constraints on polynomials in ``x = w^2``.

Every frequency-domain requirement of a tuning spec is a ratio of two
polynomials in ``x = w^2`` compared with a constant on a frequency band:
``a(x) - c b(x) >= 0`` (or ``<= 0``) for ``x`` in ``[x_lo, x_hi]``. The
polynomials are built by :func:`x_polys` from the closed loop, with the same
code for CasADi symbols (the NLP backend evaluates them on a grid) and for
exact rationals (:mod:`sea_tune.tuning.verify` decides them exactly).

:func:`resolve` fills every default of a :class:`~sea_tune.tuning.spec.TuneSpec`
from the problem and its reference design; the backends solve the resulting
:class:`Resolved` problem and :mod:`sea_tune.tuning.loop` verifies their answers.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from itertools import product
from typing import Any

import numpy as np

from ..analysis.metrics import (
    linear_band_nodes,
    log_band_nodes,
    peak_from_damping,
    peak_gain,
    peak_numeric,
    resonance_peak_db,
    resonance_peak_db_numeric,
)
from ..design.reference import reference_design
from ..design.rules import closed_loop
from ..errors import ParameterError, UnattainableTargetError
from ..exact.poly import Poly, abs2, pmul, pscale, psub, re_product_conj
from ..model.controllers import Addon, ClosedLoopPolys, Controller
from ..model.gains import AddonGains, Gains
from ..model.problem import Problem
from ..units import TWO_PI
from .tolerances import TOLERANCES
from .spec import ALPHA_KEYS, SCENARIO_KEYS, TuneSpec, check_free, default_bounds

REF_RTOL = TOLERANCES.reference
REF_TOL_DB = TOLERANCES.reference_db
SENSOR_WORDS = {"torque": "torque", "motor_velocity": "motor-velocity", "output_acceleration": "output-acceleration"}


def x_polys(cl: ClosedLoopPolys, sensors: tuple[str, ...]) -> dict[str, Poly]:
    """The polynomials in ``x = w^2`` the constraints are made of (generic number type).

    ``h2n/h2d`` is ``|H|^2/|H(0)|^2``; ``zr/zd2`` is ``Re Z``; ``zn2/zd2`` is
    ``|Z|^2``; ``t2_<sensor>/td2`` is ``|T|^2``; ``e2n/e2d`` is ``|1 - H|^2``.
    (Z and the noise sensitivities share the denominator ``char``, so ``td2``
    is ``zd2``.) :func:`sampled_quantities` gives the same names for the
    sampled loop.
    """
    n0, d0 = cl.h_num[0], cl.h_den[0]
    hn2, hd2 = abs2(cl.h_num), abs2(cl.h_den)
    out = {
        "h2n": pscale(hn2, d0 * d0),
        "h2d": pscale(hd2, n0 * n0),
        "zr": re_product_conj(cl.z_num, cl.char),
        "zn2": abs2(cl.z_num),
        "zd2": abs2(cl.char),
        "td2": abs2(cl.char),
        "e2n": abs2(psub(cl.h_den, cl.h_num)),
        "e2d": hd2,
    }
    for s in sensors:
        out[f"t2_{s}"] = abs2(cl.t_num[s])
    return out


def sampled_quantities(fr: Mapping[str, tuple[Any, Any]], dc: tuple[Any, Any], conj: Any,
                       ref: Mapping[str, tuple[Any, Any]] | None = None) -> dict[str, Any]:
    """The quantities of :func:`x_polys`, for the sampled loop, from its (numerator, denominator) pairs.

    ``fr`` is :func:`sea_tune.analysis.sampled.loop_fractions` output at some
    frequencies (any number type: numpy, arb series, CasADi pairs), ``dc`` the
    numerator and denominator of H at DC, ``conj`` the conjugation of that
    type, ``ref`` the reference loop's fractions at the same frequencies (for
    the tracking constraint). Each value's *real part* is the quantity (the
    imaginary parts of ``x conj x`` vanish). Everything is a product of entire
    functions: no division.
    """
    nh, dh = fr["H"]
    nz, dz = fr["Z"]
    n0, d0 = dc
    eh = dh - nh
    out = {
        "h2n": nh * conj(nh) * (d0 * d0),
        "h2d": dh * conj(dh) * (n0 * n0),
        "zr": nz * conj(dz),
        "zn2": nz * conj(nz),
        "zd2": dz * conj(dz),
        "td2": dh * conj(dh),  # the noise sensitivities share H's denominator P char
        "e2n": eh * conj(eh),
        "e2d": dh * conj(dh),
    }
    for key, (nt, _) in fr.items():
        if key.startswith("T:"):
            out[f"t2_{key[2:]}"] = nt * conj(nt)
    if ref is not None:
        rn, rd = ref["H"]
        re_ = rd - rn
        out["ref_e2n"] = re_ * conj(re_)
        out["ref_e2d"] = rd * conj(rd)
    return out


@dataclass(frozen=True)
class Constraint:
    """``a(x) - c b(x) (>= or <=) 0`` on ``[lo_hz, hi_hz]`` (``hi_hz = inf`` allowed).

    Attributes
    ----------
    name : str
        Identifier used in ``binding`` and in conflict reports.
    words : str
        The requirement in words, for reports.
    a, b : str
        Keys of :func:`x_polys` (``b`` may be ``"*"``-joined with a constant
        polynomial supplied in ``extra``).
    c : float
    sense : {">=", "<="}
    lo_hz, hi_hz : float
        Band; ``lo_hz == hi_hz`` is a single frequency.
    passivity_like : bool
        Normalise by ``|Z|`` rather than ``c b`` in the NLP (``c`` may be 0).
    extra_a, extra_b : tuple of float or str, optional
        Fixed polynomials (ascending, in x) multiplying ``a`` and ``b``: the
        reference curve of a tracking constraint. For the sampled loop they
        are the names ``"ref_e2d"`` and ``"ref_e2n"`` of
        :func:`sampled_quantities` instead.
    every_scenario : bool
        Must hold in every scenario of the spec (stability-type requirements:
        passivity and its margin), not only on the nominal model.
    integral : bool
        Not a bound at each frequency but one on a mean over the band:
        ``noise_rms``, the total noise PSD ``sum_s mean |T_s|^2 sigma_s^2`` on
        the nodes :attr:`Resolved.rms_hz` is at most ``c`` (``a`` and ``b``
        unused). It has no grid to cut; its check is the report's integral.
    """

    name: str
    words: str
    a: str
    b: str
    c: float
    sense: str
    lo_hz: float
    hi_hz: float
    passivity_like: bool = False
    extra_a: tuple[Any, ...] | str | None = None
    extra_b: tuple[Any, ...] | str | None = None
    every_scenario: bool = False
    integral: bool = False

    def polys(self, xp: Mapping[str, Poly], as_float: bool = False) -> tuple[Poly, Poly]:
        """``(a, b)`` for this constraint from :func:`x_polys` output.

        ``as_float`` converts the fixed reference polynomials to floats, for
        symbolic (CasADi) ``xp``.
        """
        a, b = xp[self.a], xp[self.b]
        conv = (lambda p: [float(c) for c in p]) if as_float else list  # noqa: E731
        if self.extra_a is not None:
            a = pmul(a, conv(self.extra_a))
        if self.extra_b is not None:
            b = pmul(b, conv(self.extra_b))
        return a, b

    def quantities(self, q: Mapping[str, Any]) -> tuple[Any, Any]:
        """``(a, b)`` from :func:`sampled_quantities` output (the sampled loop's counterpart of :meth:`polys`)."""
        a, b = q[self.a], q[self.b]
        if isinstance(self.extra_a, str):
            a = a * q[self.extra_a]
        if isinstance(self.extra_b, str):
            b = b * q[self.extra_b]
        return a, b

    @property
    def point(self) -> bool:
        return self.lo_hz == self.hi_hz


@dataclass(frozen=True)
class Scenario:
    """One variation of the problem that stability-type requirements must survive.

    Attributes
    ----------
    name : str
        For reports, e.g. ``"delay 2, stiffness -10 %"``; ``"nominal"`` for the problem itself.
    problem : Problem
        The problem with the varied plant and implementation.
    """

    name: str
    problem: Problem


@dataclass
class Resolved:
    """A spec with every default filled in from the problem and reference design."""

    controller: Controller
    problem: Problem
    spec: TuneSpec
    free: list[str]
    fixed: dict[str, float]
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
    #: ``start`` is a warm start (a neighbouring solution), not the reference design
    warm_started: bool = False
    #: ``(k, m)``: solve from every m-th start point only, from the k-th (one part of a split multi-start)
    start_part: tuple[int, int] | None = None
    #: grid cuts the warm start's own solve needed (Hz, by constraint), added to the initial grids
    warm_cuts: dict[str, np.ndarray] = field(default_factory=dict)
    #: what a backend computed that its infeasibility diagnosis can reuse (not part of the problem)
    artefacts: dict[str, Any] = field(default_factory=dict)

    @property
    def model(self) -> str:
        """``"ideal"`` or ``"implementation"``: the problem's model, on which every constraint is posed."""
        return self.problem.model


def scenarios_of(problem: Problem, spec: TuneSpec) -> list[Scenario]:
    """The nominal problem first, then every corner of ``spec.scenarios`` (see :class:`~sea_tune.tuning.spec.TuneSpec`)."""
    table = dict(spec.scenarios or {})
    impl = problem.implementation
    if impl is None:
        if "delay_samples" in table:
            raise ParameterError("tune.scenarios.delay_samples needs the implementation model: add an [implementation] table, or drop --ideal")
        if table:  # the ideal path poses and verifies the nominal plant only: refuse rather than certify less than it says
            raise ParameterError(f"tune.scenarios ({', '.join(sorted(table))}) are tuned and certified on the implementation model "
                                 "only: drop --ideal (or add an [implementation] table), or remove tune.scenarios")
    elif "delay_samples" not in table:
        table["delay_samples"] = (impl.delay_samples, impl.delay_samples + 1)  # robust to one more sample
    axes = [(k, sorted(set(table[k]) | ({impl.delay_samples} if k == "delay_samples" else {0.0}))) for k in SCENARIO_KEYS if k in table]
    out = [Scenario("nominal", problem)]
    for corner in product(*[vals for _, vals in axes]):
        setting = dict(zip([k for k, _ in axes], corner))
        if all(setting[k] == (impl.delay_samples if k == "delay_samples" else 0.0) for k in setting):
            continue  # the nominal problem itself
        p = problem
        words = []
        for k, x in setting.items():
            if k == "delay_samples":
                if x != impl.delay_samples:
                    words.append(f"delay {x}")
                p = replace(p, implementation=p.implementation.with_delay(int(x)))
            elif x:
                words.append(f"{k} {100 * x:+g} %")
                pl = p.plant
                p = replace(p, plant=replace(pl, **{k: getattr(pl, k) * (1 + x)}))
        out.append(Scenario(", ".join(words), p))
    return out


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
    ref_bw = ref_cl.bandwidth_hz()
    if not (math.isfinite(ref_bw) and ref_bw > 0):
        why = "is unstable" if math.isnan(ref_bw) else "has no -3 dB crossing below the Nyquist frequency"
        raise UnattainableTargetError(
            f"the reference design for {controller.name} ({ref_src}) {why} on the {problem.model} model, so it sets no "
            "budgets; give tune.bandwidth_hz, tune.resonance_peak_db, tune.noise_asd_max and tune.tracking_error_max "
            "yourself, or retune the problem's targets"
        )
    flat_ref = ref_gains.as_dict()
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
    bounds = {n: spec.bounds.get(n, default_bounds(n, flat_ref[n])) for n in free}
    start = {n: min(max(flat_ref[n], bounds[n][0]), bounds[n][1]) for n in free}
    fixed = {k: x for k, x in flat_ref.items() if k not in free}
    # the top of the bands: the sampled loop's responses hold below the Nyquist frequency
    top = problem.implementation.nyquist_hz * (1 - 1e-6) if sampled else math.inf

    bw = target
    addon_only = isinstance(controller, Addon) and set(free) <= set(ALPHA_KEYS) | {"filter_hz", "inner_filter_hz"}
    h_ref = ref_cl  # the design the torque-transfer budgets (bandwidth, peak, tracking) come from
    h_ref_gains = ref_gains
    if addon_only and sampled:
        # only the add-on moves, and on the sampled loop it moves H a little (the DOB's nominal model no
        # longer cancels exactly): the torque-transfer budgets (peak, tracking) are the inner loop's alone
        # (alpha = 0), the noise budgets stay the reference's, and the bandwidth is no target (a wide
        # window, half to twice the inner loop's, only keeps the loop in range)
        h_ref_gains = AddonGains(inner=ref_gains.inner, alpha=0.0, filter_hz=ref_gains.filter_hz)
        h_ref = closed_loop(controller, problem, h_ref_gains)
        h_bw = h_ref.bandwidth_hz()
        if spec.bandwidth_hz is None and math.isfinite(h_bw) and h_bw > 0:
            bw = (h_bw * 0.5, min(h_bw * 2.0, top * 0.99))
        elif spec.bandwidth_hz is None:
            bw = (ref_bw * 0.5, min(ref_bw * 2.0, top * 0.99))
    elif spec.bandwidth_hz is None and addon_only:
        # only the add-on moves, and it leaves H alone: the target is the inner loop's own bandwidth
        bw = ref_bw
    cons: list[Constraint] = []
    if isinstance(bw, tuple):
        lo_bw, hi_bw = bw
        bw_words = f"bandwidth in [{lo_bw:g}, {hi_bw:g}] Hz"
        omega0 = TWO_PI * math.sqrt(lo_bw * hi_bw)
    else:
        lo_bw, hi_bw = bw * (1 - spec.bandwidth_rtol), bw * (1 + spec.bandwidth_rtol)
        bw_words = f"bandwidth {bw:g} Hz"
        omega0 = TWO_PI * bw
        cons.append(Constraint("bandwidth_eq", bw_words, "h2n", "h2d", 0.5, ">=", bw, bw))
    if hi_bw >= top:
        raise ParameterError(f"tune.bandwidth_hz = {bw!r} is not below the Nyquist frequency {top:g} Hz of the implementation; lower it")
    cons.append(Constraint("bandwidth_low", bw_words + " (|H| >= |H(0)|/sqrt 2 below it)", "h2n", "h2d", 0.5, ">=", 0.0, lo_bw))
    cons.append(Constraint("bandwidth_high", bw_words + " (|H| < |H(0)|/sqrt 2 above it)", "h2n", "h2d", 0.5, "<=", hi_bw, hi_bw))

    if spec.damping_ratio is not None:
        peak_db = peak_from_damping(spec.damping_ratio)
    elif spec.resonance_peak_db is not None:
        peak_db = spec.resonance_peak_db
    elif sampled:
        peak_db = resonance_peak_db_numeric(h_ref.H, top) + REF_TOL_DB
    else:
        peak_db = resonance_peak_db(h_ref.H) + REF_TOL_DB
    below = "" if not sampled else f" below {top / (1 - 1e-6):g} Hz"
    cons.append(Constraint("resonance_peak", f"resonance peak <= {peak_db:.4g} dB{below}", "h2n", "h2d", 10 ** (peak_db / 10), "<=", 0.0, top))

    noise_ref = {}
    f0_ref = omega0 / TWO_PI
    pen_hz, pen_w = log_band_nodes((f0_ref * 1e-3, min(f0_ref * 100, top)))
    budgets = dict(spec.noise_asd_max or {})
    for s in controller.sensors:
        sigma = problem.sensors.sigma(s)
        pk, _ = peak_numeric(ref_cl.T[s], top) if sampled else peak_gain(ref_cl.T[s])
        if s not in budgets and pk > 0:  # a sensor the reference does not feed back sets no budget
            budgets[s] = pk * sigma * (1 + REF_RTOL)
        if s in budgets:
            b = budgets[s]
            cons.append(Constraint(f"noise:{s}", f"{SENSOR_WORDS[s]}-noise ASD <= {b:.4g} N m{below}", f"t2_{s}", "td2", (b / sigma) ** 2, "<=", 0.0, top))
        noise_ref[s] = (sigma, float(np.sum(pen_w * (ref_cl.T[s].mag(TWO_PI * pen_hz) * sigma) ** 2)))
    extra = sorted(set(budgets) - set(controller.sensors))
    if extra:
        raise ParameterError(f"tune.noise_asd_max: {controller.name} does not use sensor(s) {extra}; it uses {list(controller.sensors)}")
    rms_hz = rms_w = None
    if spec.noise_rms_max is not None:
        band = problem.analysis.noise_band_hz
        rms_hz, rms_w = linear_band_nodes(band)
        cons.append(Constraint("noise_rms", f"total noise RMS <= {spec.noise_rms_max:.4g} N m (white sensor noise on {band[0]:g}-{band[1]:g} Hz)",
                               "", "", spec.noise_rms_max ** 2, "<=", band[0], band[1], integral=True))

    t = spec.tracking_error_max
    if t == "reference":
        whose = "the inner loop's alone" if h_ref is not ref_cl else "the reference's"
        words = f"tracking error |1 - H| no larger than {whose} up to {spec.tracking_band_hz:g} Hz"
        if sampled:
            extra_a, extra_b = "ref_e2d", "ref_e2n"
        else:
            rp = x_polys(controller.closed_loop(problem.plant, ref_gains, exact=True), controller.sensors)
            extra_a, extra_b = tuple(rp["e2d"]), tuple(rp["e2n"])
        cons.append(Constraint("tracking", words, "e2n", "e2d", (1 + REF_RTOL) ** 2, "<=", 0.0, spec.tracking_band_hz,
                               extra_a=extra_a, extra_b=extra_b))
    elif t is not None:
        cons.append(Constraint("tracking", f"tracking error |1 - H| <= {t:g} up to {spec.tracking_band_hz:g} Hz", "e2n", "e2d", float(t) ** 2, "<=", 0.0, spec.tracking_band_hz))
    where = "" if len(scen) == 1 else f" in {len(scen)} scenarios ({'; '.join(x.name for x in scen)})"
    if spec.passive:
        if sampled:
            fp = problem.implementation.passivity_hz
            cons.append(Constraint("passivity", f"passive apparent impedance (Re Z >= 0 on 0-{fp:g} Hz){where}", "zr", "zd2", 0.0, ">=", 0.0, fp,
                                   passivity_like=True, every_scenario=True))
        else:
            cons.append(Constraint("passivity", f"passive apparent impedance (Re Z >= 0 at all frequencies){where}", "zr", "zd2", 0.0, ">=", 0.0, math.inf,
                                   passivity_like=True, every_scenario=True))
    if spec.passivity_margin > 0:
        lo, hi = spec.margin_band_hz
        if hi >= top:
            raise ParameterError(f"tune.margin_band_hz {list(spec.margin_band_hz)!r} must end below the Nyquist frequency {top:g} Hz")
        cons.append(Constraint("passivity_margin", f"Re Z >= {spec.passivity_margin:g} N m s/rad over {lo:g}-{hi:g} Hz{where}", "zr", "zd2",
                               spec.passivity_margin, ">=", lo, hi, passivity_like=True, every_scenario=True))
    if spec.delay_margin_ms is not None and not sampled:
        raise ParameterError("tune.delay_margin_ms needs the implementation model: add an [implementation] table, or drop --ideal")

    f0 = omega0 / TWO_PI
    hi_grid = math.log10(f0) + 2 if not sampled else min(math.log10(f0) + 2, math.log10(top))
    grid = np.logspace(math.log10(f0) - 3, hi_grid, 5 * spec.grid_per_decade + 1)
    obj, obj_w = log_band_nodes(spec.impedance_band_hz or problem.analysis.impedance_band_hz)
    return Resolved(controller, problem, spec, free, fixed, start, bounds, cons, omega0, ref_gains, ref_src, noise_ref, obj, grid, scen,
                    h_ref_gains, obj_w, pen_hz, pen_w, rms_hz, rms_w)


def initial_grids(r: Resolved, *, warm: bool = True) -> dict[str, np.ndarray]:
    """Each banded constraint's grid: the common grid inside its band, plus the band's ends (and, with
    ``warm``, the warm start's cuts inside the band)."""
    out = {}
    for c in r.constraints:
        if c.point or c.integral:
            continue
        g = r.grid_hz[(r.grid_hz >= c.lo_hz) & (r.grid_hz <= c.hi_hz)]
        ends = [x for x in (c.lo_hz, c.hi_hz) if 0 < x < math.inf]
        cuts = np.asarray(r.warm_cuts.get(c.name, []) if warm else [], float)
        cuts = cuts[(cuts > c.lo_hz) & (cuts <= c.hi_hz)]
        out[c.name] = np.unique(np.concatenate([g, ends, cuts]))
    return out


def gains_at(r: Resolved, values: Mapping[str, float]) -> Gains:
    """Gains from free values (clipped into their bounds: IPOPT may step 1e-8 outside) and the fixed ones."""
    flat = dict(r.fixed)
    flat.update({k: min(max(float(x), r.bounds[k][0]), r.bounds[k][1]) for k, x in values.items()})
    return r.controller.gains_from_dict(flat)


def objective_parts(r: Resolved, gains: Gains) -> dict[str, float]:
    """The objective's parts at ``gains`` on the problem's model (floating point).

    ``impedance_db`` is the mean of 20 log10 |Z| over log-frequency on the
    impedance band (the report's ``impedance_db_mean`` on the same band);
    ``noise_penalty`` is ``noise_weight`` times the sum over sensors of their
    mean noise PSD relative to the reference's (0 without a weight).
    """
    cl = closed_loop(r.controller, r.problem, gains)
    parts = {"impedance_db": float(np.sum(r.objective_w * 20 * np.log10(cl.Z.mag(TWO_PI * r.objective_hz)))), "noise_penalty": 0.0}
    if r.spec.noise_weight > 0:
        pen = sum(float(np.sum(r.penalty_w * (cl.T[s].mag(TWO_PI * r.penalty_hz) * sigma) ** 2)) / ref for s, (sigma, ref) in r.noise_ref.items())
        parts["noise_penalty"] = r.spec.noise_weight * pen
    return parts


def objective_value(r: Resolved, gains: Gains) -> float:
    """The objective at ``gains``: the sum of :func:`objective_parts`."""
    return float(sum(objective_parts(r, gains).values()))


#: fixed starts of every solve besides the reference: a Halton design in the log-gain box within this
#: factor of the reference (seed-independent, so that every seed and every multistart count sees them)
CORE_STARTS = 4
CORE_SPAN = 10.0


_PRIMES = (2, 3, 5, 7, 11, 13, 17, 19, 23, 29, 31, 37, 41, 43, 47, 53)


def halton(n: int, d: int) -> np.ndarray:
    """Points 1..n of the unscrambled Halton sequence in ``[0, 1)^d`` (point 0 is the origin).

    The radical inverse of the index in the first ``d`` primes; the same
    points as ``scipy.stats.qmc.Halton(d, scramble=False).random(n + 1)[1:]``,
    without importing scipy.stats (0.75 s of every ``solve``).
    """
    if d > len(_PRIMES):
        raise ValueError(f"halton: at most {len(_PRIMES)} dimensions, got {d}")
    out = np.zeros((n, d))
    for j, b in enumerate(_PRIMES[:d]):
        for i in range(1, n + 1):
            f, x, k = 1.0, 0.0, i
            while k:
                f /= b
                x += f * (k % b)
                k //= b
            out[i - 1, j] = x
    return out


def start_points(r: Resolved, n: int) -> list[np.ndarray]:
    """Starting points in log-gains: the start, a fixed design, then ``n - 1`` seeded random points.

    The start (the reference or the warm start) comes first; then
    :data:`CORE_STARTS` points of an unscrambled Halton sequence within
    :data:`CORE_SPAN` times the start either side (the same for every seed:
    on the default problem under ``--ideal`` the best cascaded PID lies about
    10x from the Table 2 gains in the integral gains, out of reach of most
    random starts); then ``n - 1`` seeded uniform points up to 3x either side.
    Every point is clipped into the bounds. A warm start with ``n = 1`` is
    the one start: a continuation from a neighbouring solution (the fronts'
    chains), not a fresh search.
    """
    rng = np.random.default_rng(r.spec.seed)
    x_start = np.array([math.log(r.start[k]) for k in r.free])
    lb = np.array([math.log(r.bounds[k][0]) for k in r.free])
    ub = np.array([math.log(r.bounds[k][1]) for k in r.free])
    if r.warm_started and n == 1:
        return [x_start]
    core = halton(CORE_STARTS, x_start.size)
    fixed = [np.clip(x_start + (2 * h - 1) * math.log(CORE_SPAN), lb, ub) for h in core]
    rand = [np.clip(x_start + rng.uniform(-1.0, 1.0, size=x_start.size) * math.log(3.0), lb, ub) for _ in range(n - 1)]
    return [x_start, *fixed, *rand]


def values_from_log(r: Resolved, x: np.ndarray) -> dict[str, float]:
    """Free gains from log values, clipped into their bounds."""
    return {n: min(max(math.exp(xi), r.bounds[n][0]), r.bounds[n][1]) for n, xi in zip(r.free, x)}
