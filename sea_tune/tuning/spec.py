"""Tuning specifications: the ``[tune]`` table and the :class:`TuneSpec` object.

Every field has a default derived from the problem, so an empty spec is a
complete one. The defaults make the tuned controller "no worse than the
reference design" in resonance peak, each sensor's noise-ASD peak and
low-frequency tracking error, at the problem's target bandwidth, while
minimising the apparent impedance. The reference design is the problem's
``[cpid]`` gains for cpid (or Vallery-style starting gains when there are
none) and the paper's analytic tuning for every other controller.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from typing import Any

from .. import _validate as v
from ..errors import ParameterError, ProblemFileError
from ..model.controllers import Controller
from ..model.gains import NON_TUNABLE
from ..model.plant import SENSORS
from ..model.problem import Problem

METHODS = ("auto", "nlp", "convex")
BUDGETS = ("reference", "problem")
#: tune.objective: the mean of 20 log10 |Z| over log-frequency on the impedance band, or its worst value there
OBJECTIVES = ("mean_db", "max_db")
#: the keys of tune.scenarios: whole samples of delay, and relative plant errors
SCENARIO_KEYS = ("delay_samples", "inertia", "damping", "stiffness")
#: the largest tune.robustness: a model error of +-50 % is a different actuator, not an error
MAX_ROBUSTNESS = 0.5
MAX_SCENARIO_DELAY = 100  # as implementation.delay_samples: the loop's degree grows with the delay


def _scenarios(table: Any) -> dict[str, tuple[float, ...]]:
    """Validate ``tune.scenarios``: lists of delays (whole samples) and of relative errors above -1."""
    if not isinstance(table, Mapping):
        raise ParameterError(f"tune.scenarios must be a table such as {{ delay_samples = [1, 2], stiffness = [-0.1, 0.1] }}, got {table!r}")
    unknown = sorted(set(table) - set(SCENARIO_KEYS))
    if unknown:
        raise ParameterError(f"tune.scenarios: unknown key(s) {unknown}; it takes {', '.join(SCENARIO_KEYS)}")
    out: dict[str, tuple[float, ...]] = {}
    for key, vals in table.items():
        if isinstance(vals, (int, float)) and not isinstance(vals, bool):
            vals = [vals]
        if not isinstance(vals, (list, tuple)) or not vals:
            raise ParameterError(f"tune.scenarios.{key} must be a non-empty list, got {vals!r}")
        v.count(f"the number of tune.scenarios.{key} values", len(vals), "scenario_values")
        if key == "delay_samples":
            if not all(isinstance(x, int) and not isinstance(x, bool) and 0 <= x <= MAX_SCENARIO_DELAY for x in vals):
                raise ParameterError(f"tune.scenarios.delay_samples must list whole numbers of samples from 0 to "
                                     f"{MAX_SCENARIO_DELAY} (the [implementation] limit), got {list(vals)!r}")
            out[key] = tuple(int(x) for x in vals)
        else:
            errs = tuple(v.real(f"tune.scenarios.{key}", x) for x in vals)
            if any(e <= -1 for e in errs):
                raise ParameterError(f"tune.scenarios.{key} lists relative errors; each must be above -1 (-100 %), got {list(vals)!r}")
            out[key] = errs
    # every corner is a whole loop more in each solve; the nominal value (0, or the problem's delay) is a corner value too
    corners = math.prod(len(set(x) | {0.0}) if k != "delay_samples" else len(set(x)) + 1 for k, x in out.items())
    v.count("the number of tune.scenarios corners (values per key, the nominal one included, multiplied)", corners,
            "scenario_corners")
    return out


@dataclass(frozen=True)
class TuneSpec:
    """What the tuner optimises and the constraints it must certify.

    Parameters
    ----------
    free : tuple of str, optional
        Gains to optimise; the others stay at the reference design. Default:
        the controller's tunable gains (all five for cpid, K_P and K_D for
        FSFt, FSFm and PD, K_P, K_D, K_C for MRAC, alpha for an add-on).
    bounds : dict, optional
        ``{gain: (low, high)}``; both positive, as gains are optimised in
        log-space. Default: a factor 100 either side of the reference
        (``alpha`` in [1e-4, 1]).
    bandwidth_hz : float or (float, float), optional
        -3 dB torque bandwidth, Hz: a number is an equality (within
        ``bandwidth_rtol``), a pair a band. Default: the problem's target.
        It moves the target only: the reference design, and so the default
        budgets and bounds, stay those of the problem's own target. When only
        an add-on's alpha or filter is free, H cannot move, and the default
        is the inner loop's own bandwidth.
    bandwidth_rtol : float
        Relative tolerance of an equality bandwidth.
    resonance_peak_db : float, optional
        Upper bound on ``max |H| / |H(0)|`` in dB. Default: the reference's peak.
    damping_ratio : float, optional
        Alternative to ``resonance_peak_db``: the peak of a 2nd-order loop
        with this damping ratio (0 dB for zeta >= 1/sqrt(2)).
    passive : bool
        Require exact passivity of Z (default True).
    passivity_margin : float
        Require ``Re Z >= passivity_margin`` (N m s/rad) on ``margin_band_hz``.
    margin_band_hz : (float, float)
        Band of the passivity margin, Hz.
    noise_asd_max : dict, optional
        ``{sensor: max noise ASD in N m}`` over all frequencies. A sensor not
        named keeps its default, the reference's ASD peak.
    noise_rms_max : float, optional
        Bound on the total RMS noise torque (N m) of all the controller's
        sensors together (the root sum of squares of each sensor's RMS, white
        noise spread flat over ``analysis.noise_band_hz``): the fronts'
        ``noise_rms``. Posed in the NLP by composite Gauss-Legendre on the
        noise band (:func:`~sea_tune.analysis.metrics.linear_band_nodes`) and
        verified with the report's adaptive integral. None: no bound.
    noise_weight : float
        Weight of the noise penalty in the objective: for each sensor, its
        noise PSD ``(|T| sigma)^2`` averaged over log-frequency on the
        constraint grid's span, relative to the reference design's (so 1
        means "as noisy as the reference"). Results report the impedance
        part and the penalty part separately (``objective_parts``).
    tracking_error_max : float or "reference" or None
        Bound on ``|1 - H(jw)|`` over ``tracking_band_hz``; ``"reference"``
        bounds it by the reference design's ``|1 - H|`` at every frequency.
    tracking_band_hz : float
        Upper end of the tracking band, Hz (it starts at 0).
    impedance_band_hz : (float, float), optional
        Band of the objective, the mean of 20 log10 |Z| over log-frequency
        (:func:`sea_tune.analysis.metrics.log_band_nodes`), Hz. Default: the
        problem's ``analysis.impedance_band_hz``, so that the objective and
        the report's ``impedance_db_mean`` are one figure.
    objective : {"mean_db", "max_db"}
        ``"mean_db"`` (default) minimises the mean of 20 log10 |Z| over
        log-frequency on the impedance band; ``"max_db"`` its worst value on
        the same nodes and the band's two ends (posed in the NLP with an
        epigraph variable; the convex paths refuse it).
    impedance_excess_db : float, optional
        The tuned |Z| may exceed the reference design's by at most this many
        dB anywhere in the impedance band (negative: it must lie that far
        below the reference everywhere). Posed on the grid and proved like
        every constraint. Default: 0 dB in a robust solve
        (``robustness > 0``), none in a nominal one (``robustness = 0``, the
        ideal model), so that nominal optima stay what they were; ``false``
        poses none.
    grid_per_decade : int
        Density of the constraint grid (log-spaced, 1e-3 to 1e2 times the bandwidth).
    multistart : int
        Starting points of the NLP besides a fixed, seed-independent design:
        the first is the reference or the warm start, the other
        ``multistart - 1`` are seeded random points up to 3x from it. Every
        solve also starts from 4 fixed Halton points within 10x of it
        (:func:`sea_tune.tuning.starts.start_points`). More starts only
        add candidates: the answer never gets worse.
    seed : int
        Seed of the random starting points.
    max_cuts : int
        Rounds of grid refinement at violating frequencies before giving up.
    method : {"auto", "nlp", "convex"}
        ``"convex"`` solves an add-on's alpha as an LP/SOS problem; ``"auto"``
        uses it where it applies and the NLP elsewhere. The convex paths
        exist for the ideal model only (the sampled loop's passivity is not
        affine in alpha).
    convex_passivity : {"sos", "lp"}
        On the convex path, impose passivity exactly as a sum-of-squares
        condition (default) or on the frequency grid as an LP.
    scenarios : dict, optional
        Variations that must all be stable and passive (on the certified
        band, and with the passivity margin) at once, every corner of:
        ``delay_samples`` (a list of whole samples; implementation model
        only) and relative errors of ``inertia``, ``damping`` and
        ``stiffness`` (lists such as ``[-0.1, 0.1]``; the nominal plant is
        always included). Default for the implementation model:
        ``{delay_samples = [n, n + 1]}``, robust to one more sample of delay
        than the problem's n. The other targets hold on the nominal model.
    delay_margin_ms : float, optional
        Require at least this much extra delay before instability, ms
        (implementation model: proved for every whole number of extra
        samples up to it, and the margin on the exact discrete loop).
    budgets : {"reference", "problem"}
        Where the default budgets (peak, noise, tracking) and bounds come
        from: ``"reference"`` (default), a reference design at the target
        bandwidth (see :func:`sea_tune.design.reference.reference_design`);
        ``"problem"``, the reference design at the problem's own target.
    robustness : float, optional
        The relative error of the plant model (0.1 is +-10 %) that the design
        must survive (see :mod:`sea_tune.tuning.robust`): stable and passive on
        the certified band, with a passivity margin, at every corner of
        +-robustness in inertia, damping and stiffness with the problem's
        delay and one more sample, every mode decaying by at least
        ``STABILITY_DELTA`` per sample, and all of it again with the gains
        rounded to float32. Default: 0.1 on the implementation model (0 with
        ``tune.scenarios``, which then say what to survive); 0 is today's
        nominal design (the problem's delay and one more sample only). The
        ideal model takes 0 only.
    overshoot_pct : float, optional
        Upper bound of the torque step's overshoot, % of its final value
        (implementation model). Posed in the NLP on the sampled loop's step
        response (:mod:`sea_tune.tuning.backends.ipopt.step_terms`) and proved
        by :func:`~sea_tune.analysis.step_proof.prove_step`; nominal model only.
    settling_time_ms : float, optional
        Upper bound of the step's settling time, ms: ``|y - y_ss| <=
        settling_band y_ss`` from this time on (proved, like the overshoot).
    rise_time_ms : float, optional
        Upper bound of the step's rise time, ms, posed as reaching 90 % of the
        final value by then (which bounds the 10-90 % rise time; proved in
        ball arithmetic at that time).
    settling_band : float
        The band of ``settling_time_ms``, a fraction of the final value in (0, 1).
    """

    free: tuple[str, ...] | None = None
    bounds: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    bandwidth_hz: float | tuple[float, float] | None = None
    bandwidth_rtol: float = 1e-3
    resonance_peak_db: float | None = None
    damping_ratio: float | None = None
    passive: bool = True
    passivity_margin: float = 0.0
    margin_band_hz: tuple[float, float] = (0.1, 10.0)
    noise_asd_max: Mapping[str, float] | None = None
    noise_rms_max: float | None = None
    noise_weight: float = 0.0
    tracking_error_max: float | str | None = "reference"
    tracking_band_hz: float = 1.0
    impedance_band_hz: tuple[float, float] | None = None
    objective: str = "mean_db"
    impedance_excess_db: float | bool | None = None
    grid_per_decade: int = 16
    multistart: int = 4
    seed: int = 0
    max_cuts: int = 8
    method: str = "auto"
    convex_passivity: str = "sos"
    scenarios: Mapping[str, Sequence[float]] | None = None
    delay_margin_ms: float | None = None
    budgets: str = "reference"
    robustness: float | None = None
    overshoot_pct: float | None = None
    settling_time_ms: float | None = None
    rise_time_ms: float | None = None
    settling_band: float = 0.02

    def __post_init__(self) -> None:
        # each group checks and normalises its fields in place (a frozen dataclass: object.__setattr__)
        self._check_gains()
        self._check_targets()
        self._check_noise()
        self._check_bands()
        self._check_search()
        self._check_step()

    def _check_gains(self) -> None:
        """``free`` and ``bounds``."""
        if self.free is not None:
            if isinstance(self.free, str) or not all(isinstance(n, str) for n in self.free):
                raise ParameterError(f"tune.free must be a list of gain names, got {self.free!r}")
            if not self.free:
                raise ParameterError("tune.free is empty: there is nothing to tune; name at least one gain or omit tune.free")
            object.__setattr__(self, "free", tuple(self.free))
        if not isinstance(self.bounds, Mapping):
            raise ParameterError(f"tune.bounds must be a table of [low, high] pairs, got {self.bounds!r}")
        bounds = {}
        for name, b in self.bounds.items():
            lo, hi = v.band(f"tune.bounds.{name}", b, limit="gain")
            bounds[name] = (lo, hi)
        object.__setattr__(self, "bounds", bounds)

    def _check_targets(self) -> None:
        """Bandwidth, peak or damping, passivity and its margin."""
        bw = self.bandwidth_hz
        if bw is not None:
            bw = v.band("tune.bandwidth_hz", bw) if isinstance(bw, (list, tuple)) else v.positive("tune.bandwidth_hz", bw, limit="frequency")
            object.__setattr__(self, "bandwidth_hz", bw)
        object.__setattr__(self, "bandwidth_rtol", v.positive("tune.bandwidth_rtol", self.bandwidth_rtol, limit="rtol"))
        if self.resonance_peak_db is not None:
            object.__setattr__(self, "resonance_peak_db", v.nonnegative("tune.resonance_peak_db", self.resonance_peak_db, limit="peak_db"))
        if self.damping_ratio is not None:
            object.__setattr__(self, "damping_ratio", v.positive("tune.damping_ratio", self.damping_ratio, limit="damping_ratio"))
            if self.resonance_peak_db is not None:
                raise ParameterError("give tune.resonance_peak_db or tune.damping_ratio, not both")
        if not isinstance(self.passive, bool):
            raise ParameterError(f"tune.passive must be true or false, got {self.passive!r}")
        object.__setattr__(self, "passivity_margin", v.nonnegative("tune.passivity_margin", self.passivity_margin, limit="impedance"))
        object.__setattr__(self, "margin_band_hz", v.band("tune.margin_band_hz", self.margin_band_hz))

    def _check_noise(self) -> None:
        """Noise budgets, RMS bound and weight."""
        if self.noise_asd_max is not None:
            if not isinstance(self.noise_asd_max, Mapping):
                raise ParameterError("tune.noise_asd_max must be a table {sensor = max ASD in N m}")
            unknown = sorted(set(self.noise_asd_max) - set(SENSORS))
            if unknown:
                raise ParameterError(f"tune.noise_asd_max: unknown sensor(s) {unknown}; sensors are {list(SENSORS)}")
            object.__setattr__(
                self, "noise_asd_max", {s: v.positive(f"tune.noise_asd_max.{s}", b, limit="torque_asd") for s, b in self.noise_asd_max.items()}
            )
        if self.noise_rms_max is not None:
            object.__setattr__(self, "noise_rms_max", v.positive("tune.noise_rms_max", self.noise_rms_max, limit="torque_rms"))
        object.__setattr__(self, "noise_weight", v.nonnegative("tune.noise_weight", self.noise_weight, limit="weight"))

    def _check_bands(self) -> None:
        """Tracking and impedance bands, the objective and the impedance excess."""
        t = self.tracking_error_max
        if t is not None and t != "reference":
            object.__setattr__(self, "tracking_error_max", v.positive("tune.tracking_error_max", t, 'or "reference"', limit="tracking_error"))
        object.__setattr__(self, "tracking_band_hz", v.positive("tune.tracking_band_hz", self.tracking_band_hz, limit="frequency"))
        if self.impedance_band_hz is not None:
            object.__setattr__(self, "impedance_band_hz", v.band("tune.impedance_band_hz", self.impedance_band_hz))
        if not isinstance(self.objective, str) or self.objective not in OBJECTIVES:
            raise ParameterError(f"tune.objective must be one of {', '.join(OBJECTIVES)}, got {self.objective!r}")
        if self.impedance_excess_db is not None and self.impedance_excess_db is not False:  # false: no such constraint
            object.__setattr__(self, "impedance_excess_db", v.real("tune.impedance_excess_db", self.impedance_excess_db,
                                                                   "give dB over the reference's |Z|, e.g. 0, or false for none",
                                                                   limit="excess_db"))

    def _check_search(self) -> None:
        """Grid, starts, cuts, seed, method, budgets, delay margin and scenarios."""
        for name in ("grid_per_decade", "multistart", "max_cuts"):
            val, lim = getattr(self, name), v.LIMITS[name]
            if isinstance(val, bool) or not isinstance(val, int) or not lim.low <= val <= lim.high:
                raise ParameterError(f"tune.{name} must be an integer >= {lim.low:g} and <= {lim.high:g}, got {val!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ParameterError(f"tune.seed must be a non-negative integer, got {self.seed!r}")
        if self.convex_passivity not in ("sos", "lp"):
            raise ParameterError(f'tune.convex_passivity must be "sos" or "lp", got {self.convex_passivity!r}')
        if self.method not in METHODS:
            raise ParameterError(f"tune.method must be one of {', '.join(METHODS)}, got {self.method!r}")
        if self.budgets not in BUDGETS:
            raise ParameterError(f"tune.budgets must be one of {', '.join(BUDGETS)}, got {self.budgets!r}")
        if self.delay_margin_ms is not None:
            object.__setattr__(self, "delay_margin_ms", v.positive("tune.delay_margin_ms", self.delay_margin_ms))
        if self.scenarios is not None:
            object.__setattr__(self, "scenarios", _scenarios(self.scenarios))
        if self.robustness is not None:
            rob = v.real("tune.robustness", self.robustness)
            if not 0.0 <= rob <= MAX_ROBUSTNESS:
                raise ParameterError(f"tune.robustness is a relative model error from 0 (nominal) to {MAX_ROBUSTNESS:g} "
                                     f"(+-{100 * MAX_ROBUSTNESS:g} %), got {self.robustness!r}; 0.1 is +-10 %")
            if rob > 0 and self.scenarios is not None:
                raise ParameterError("give tune.robustness or tune.scenarios, not both: robustness is the box of plant errors "
                                     "(its corners are the scenarios); set tune.robustness = 0 to keep your own tune.scenarios")
            object.__setattr__(self, "robustness", rob)

    def _check_step(self) -> None:
        """The step-response targets: finite positive bounds, and the settling band in (0, 1)."""
        if self.overshoot_pct is not None:
            object.__setattr__(self, "overshoot_pct", v.positive("tune.overshoot_pct", self.overshoot_pct,
                                                                 "give an upper bound in % of the final value, e.g. 5", limit="overshoot_pct"))
        for name in ("settling_time_ms", "rise_time_ms"):
            if getattr(self, name) is not None:
                object.__setattr__(self, name, v.positive(f"tune.{name}", getattr(self, name), "give an upper bound in ms",
                                                          limit="step_time_ms"))
        band = v.real("tune.settling_band", self.settling_band)
        if not 0.0 < band < 1.0:
            raise ParameterError(f"tune.settling_band is a fraction of the final value in (0, 1), e.g. 0.02 for 2 %, got {self.settling_band!r}")
        object.__setattr__(self, "settling_band", band)

    @classmethod
    def from_table(cls, table: Mapping[str, Any], where: str = "[tune]") -> TuneSpec:
        """Build from a problem file's ``[tune]`` table, rejecting unknown keys."""
        names = [f.name for f in fields(cls)]
        unknown = sorted(set(table) - set(names))
        if unknown:
            raise ProblemFileError(f"{where}: unknown key(s) {', '.join('tune.' + k for k in unknown)}; [tune] takes {', '.join(names)}")
        d = dict(table)
        for k in ("free",):
            if k in d and isinstance(d[k], list):
                d[k] = tuple(d[k])
        try:
            return cls(**d)
        except TypeError as exc:  # pragma: no cover - unknown keys are rejected above
            raise ProblemFileError(f"{where}: {exc}") from None

    def to_dict(self) -> dict[str, Any]:
        """As a ``[tune]``-style dict (JSON-ready)."""
        out: dict[str, Any] = {}
        for f in fields(self):
            x = getattr(self, f.name)
            out[f.name] = list(x) if isinstance(x, tuple) else (dict(x) if isinstance(x, Mapping) else x)
        out["bounds"] = {k: list(b) for k, b in self.bounds.items()}
        if self.scenarios is not None:
            out["scenarios"] = {k: list(x) for k, x in self.scenarios.items()}
        return out


def spec_from_problem(problem: Problem) -> TuneSpec:
    """The problem's ``[tune]`` table as a spec (empty table: all defaults)."""
    return TuneSpec.from_table(problem.extra.get("tune", {}), f"{problem.name} [tune]")


#: add-on gains: searched in [1e-4, 1] whatever the reference (which may be 0)
ALPHA_KEYS = ("alpha", "inner_alpha")


def default_bounds(name: str, value: float) -> tuple[float, float]:
    """Default search box of one gain around its reference value."""
    if name in ALPHA_KEYS:
        return (1e-4, 1.0)
    return (value / 100.0, value * 100.0)


def check_free(controller: Controller, free: Sequence[str], flat_ref: Mapping[str, float]) -> None:
    """Reject unknown or non-positive free gains with a message naming the fix."""
    valid = [k for k in flat_ref if k not in NON_TUNABLE]
    unknown = [n for n in free if n not in valid]
    if unknown:
        raise ParameterError(f"tune.free: unknown gain(s) {unknown} for {controller.name}; tunable gains are {valid}")
    for n in free:
        if not flat_ref[n] > 0 and n not in ALPHA_KEYS:
            raise ParameterError(
                f"tune.free: {n} = {flat_ref[n]:g} in the reference design is not positive and gains are "
                f"optimised in log-space; fix it in the problem or remove {n} from tune.free"
            )
