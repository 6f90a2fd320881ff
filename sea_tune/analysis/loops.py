"""Closed loops of a controller on a plant: the :class:`Loop` protocol, and the ideal model's :class:`ClosedLoop`.

Both models' loops (:class:`ClosedLoop` here, the implementation model's
:class:`~sea_tune.analysis.sampled.SampledLoop`) satisfy :class:`Loop`: the
summary, the metrics and the figures take a ``Loop`` and never ask which
model it is. Where the mathematics differs (exact polynomial roots against
grid searches below Nyquist, Routh against Schur), the loop's own method
carries the difference.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING, Any, ClassVar, Protocol, runtime_checkable

import numpy as np

from ..errors import ParameterError
from ..exact.passivity import PassivityCertificate, certify
from ..exact.poly import eval_jw
from ..exact.sign import is_hurwitz
from ..model.controllers import ClosedLoopPolys, Controller, get_controller
from ..model.gains import Gains
from ..model.plant import Plant
from ..model.problem import Problem
from ..units import TWO_PI
from . import metrics
from .margins import Margins, margins_from_loop
from .step import StepInfo, StepMethods, StepResponse, StepSystem
from .step_systems import StepParts, ideal_parts, ideal_system

if TYPE_CHECKING:
    import control

#: top of the ideal loop's default response grid, Hz (the continuous model has no Nyquist frequency)
IDEAL_GRID_TOP_HZ = 1000.0


@runtime_checkable
class Response(Protocol):
    """One transfer function of a loop (H, Z or a noise sensitivity), callable at ``w`` rad/s."""

    def __call__(self, w: Any) -> np.ndarray: ...

    def mag(self, w: Any) -> np.ndarray: ...

    @property
    def dc_gain(self) -> float: ...


@runtime_checkable
class PassivityVerdict(Protocol):
    """What :meth:`Loop.passivity` returns on either model.

    The ideal loop's :class:`~sea_tune.exact.passivity.PassivityCertificate`
    (exact, on every frequency) and the sampled loop's
    :class:`~sea_tune.analysis.sampled.SampledPassivity` (proved on a band).
    """

    @property
    def passive(self) -> bool: ...

    @property
    def stable(self) -> bool: ...

    @property
    def min_re_z(self) -> float: ...

    @property
    def min_re_z_hz(self) -> float: ...

    @property
    def reason(self) -> str: ...

    @property
    def band_hz(self) -> tuple[float, float]: ...

    @property
    def first_nonpassive_hz(self) -> float | None: ...


def as_frequencies_hz(f_hz: Any) -> np.ndarray:
    """``f_hz`` as a float array, checked: 1-D, non-empty, finite and >= 0 (Hz)."""
    f = np.asarray(f_hz, float)
    if f.ndim != 1 or f.size == 0 or not np.all(np.isfinite(f)) or np.any(f < 0):
        raise ParameterError("f_hz must be a non-empty 1-D array of finite frequencies >= 0, Hz")
    return f


def _frozen(a: Any) -> np.ndarray:
    a = np.array(a)
    a.flags.writeable = False
    return a


@dataclass(frozen=True, eq=False)
class FrequencyResponse:
    """A loop's responses at given frequencies, as :meth:`Loop.response` returns them.

    Computing stays apart from drawing, as in python-control's
    ``frequency_response(...).plot()``: :meth:`plot` draws what is here.

    Attributes
    ----------
    frequency_hz : ndarray
        Frequencies, Hz.
    H : ndarray
        Torque transfer ``H(j 2 pi f)`` (complex, dimensionless).
    Z : ndarray
        Apparent impedance ``Z(j 2 pi f)`` (complex), N m s/rad.
    T : dict of str to ndarray
        Each used sensor's noise sensitivity (complex), by sensor name.
    name : str
        The controller.
    model : str
        ``"ideal"`` or ``"implementation"``.
    """

    frequency_hz: np.ndarray
    H: np.ndarray
    Z: np.ndarray
    T: Mapping[str, np.ndarray] = field(default_factory=dict)
    name: str = ""
    model: str = ""

    def __post_init__(self) -> None:
        for k in ("frequency_hz", "H", "Z"):
            object.__setattr__(self, k, _frozen(getattr(self, k)))
        object.__setattr__(self, "T", {s: _frozen(v) for s, v in self.T.items()})

    def __getitem__(self, which: str) -> np.ndarray:
        """``"H"``, ``"Z"`` or ``"T_<sensor>"``, as :meth:`ClosedLoop.tf` names them."""
        if which in ("H", "Z"):
            return getattr(self, which)
        if which.startswith("T_") and which[2:] in self.T:
            return self.T[which[2:]]
        valid = ["H", "Z"] + [f"T_{s}" for s in self.T]
        raise ParameterError(f"unknown response {which!r}; valid are {valid}")

    def to_dict(self, which: Sequence[str] = ("H", "Z")) -> dict[str, Any]:
        """The frequencies, and each of ``which`` as magnitude and unwrapped phase in degrees (JSON-ready lists)."""
        out: dict[str, Any] = {"frequency_hz": self.frequency_hz.tolist()}
        for name in which:
            v = self[name]
            out[name] = {"magnitude": np.abs(v).tolist(), "phase_deg": np.degrees(np.unwrap(np.angle(v))).tolist()}
        return out

    def plot(self, which: Sequence[str] = ("H", "Z"), *, ax: Any = None, **line_kw: Any) -> Any:
        """Bode plot: for each of ``which``, ``|.|`` (log-log) above its unwrapped phase in degrees.

        Parameters
        ----------
        which : sequence of str
            ``"H"``, ``"Z"`` or ``"T_<sensor>"``, one column each.
        ax : array of matplotlib Axes, optional
            Shape ``(2, len(which))``: magnitude row over phase row. Default: a new figure.
        **line_kw
            Passed to every ``plot`` call (``label``, ``color``...).

        Returns
        -------
        matplotlib.figure.Figure
        """
        if ax is None:
            import matplotlib.pyplot as plt  # matplotlib loads here, on the first plot

            _, ax = plt.subplots(2, len(which), sharex=True, squeeze=False, figsize=(4.5 * len(which), 6))
        ax = np.asarray(ax, dtype=object).reshape(2, len(which))
        for col, name in enumerate(which):
            v = self[name]
            mag_ax, ph_ax = ax[0, col], ax[1, col]
            mag_ax.loglog(self.frequency_hz, np.abs(v), **line_kw)
            ph_ax.semilogx(self.frequency_hz, np.degrees(np.unwrap(np.angle(v))), **line_kw)
            mag_ax.set_title(f"{self.name} {name}".strip())
            mag_ax.set_ylabel("|Z| (N m s/rad)" if name == "Z" else f"|{name}|")
            ph_ax.set_ylabel("phase (deg)")
            ph_ax.set_xlabel("frequency (Hz)")
            for a in (mag_ax, ph_ax):
                a.grid(True, which="both", alpha=0.3)
        return ax[0, 0].figure


@runtime_checkable
class Loop(Protocol):
    """A controller's closed loop on one model of the plant: what every consumer may ask of it.

    :class:`ClosedLoop` (the ideal continuous model) and
    :class:`~sea_tune.analysis.sampled.SampledLoop` (the implementation model)
    satisfy it. ``H``, ``Z`` and ``T[sensor]`` are callable at ``w`` rad/s.
    ``isinstance(x, Loop)`` reads every member, so it computes ``stable``.
    """

    controller: Controller
    gains: Gains
    H: Response
    Z: Response
    T: Mapping[str, Response]
    #: ``"ideal"`` or ``"implementation"``
    model: str
    #: the model describes the loop below this frequency, Hz (inf for the ideal one)
    valid_below_hz: float
    #: how the bandwidth and peak figures are found when not proved: ``"roots"`` or ``"sampled"`` (grids)
    figures_found_by: str

    @property
    def stable(self) -> bool:
        """Exactly stable (Routh-Hurwitz for the continuous loop, Schur for the sampled one)."""
        ...

    def poles(self) -> np.ndarray: ...

    def margins(self) -> Margins: ...

    def loop_gain(self, w: np.ndarray) -> np.ndarray: ...

    def bandwidth_hz(self) -> float: ...

    def checked_bandwidth_hz(self) -> tuple[float, str]: ...

    def peak_db(self) -> float: ...

    def peak_gain(self, response: Response) -> tuple[float, float]: ...

    def noise_rms(self, band_hz: tuple[float, float], sigmas: Mapping[str, float]) -> dict[str, float]: ...

    def passivity(self) -> PassivityVerdict: ...

    def log_grid_hz(self, n: int = 500) -> np.ndarray: ...

    def response(self, f_hz: Any = None) -> FrequencyResponse: ...

    def tf(self, which: str) -> Any: ...

    def step(self, t_s: Any = None) -> StepResponse:
        """Torque's response to a unit step of ``tau_d`` at ``t_s`` (s), exact between samples too."""
        ...

    def step_info(self, settling_band: float = 0.02) -> StepInfo:
        """The step response's figures: overshoot, rise, settling and peak times, steady-state error."""
        ...


@dataclass(frozen=True)
class Rational:
    """A real rational transfer function ``num(s)/den(s)``, ascending float coefficients."""

    num: tuple[float, ...]
    den: tuple[float, ...]

    @classmethod
    def of(cls, num: Sequence[Any], den: Sequence[Any]) -> Rational:
        n = [float(c) for c in num]
        d = [float(c) for c in den]
        while len(n) > 1 and n[-1] == 0.0:
            n.pop()
        while len(d) > 1 and d[-1] == 0.0:
            d.pop()
        return cls(tuple(n), tuple(d))

    def __call__(self, w: Any) -> np.ndarray:
        """Frequency response at ``w`` rad/s (complex)."""
        w = np.asarray(w, float)
        nr, ni = eval_jw(self.num, w)
        dr, di = eval_jw(self.den, w)
        return (nr + 1j * ni) / (dr + 1j * di)

    def mag(self, w: Any) -> np.ndarray:
        """``|G(jw)|`` at ``w`` rad/s."""
        return np.abs(self(w))

    @property
    def dc_gain(self) -> float:
        """``G(0)``; ``inf`` for a pole at the origin."""
        return self.num[0] / self.den[0] if self.den[0] != 0 else math.inf

    def poles(self) -> np.ndarray:
        """Roots of the denominator, rad/s."""
        return np.roots(self.den[::-1]) if len(self.den) > 1 else np.empty(0)

    def tf(self) -> control.TransferFunction:
        """As a :class:`control.TransferFunction` (python-control wants descending powers).

        python-control is imported here, on first use: it costs about 1.5 s.
        """
        import control

        return control.tf(list(self.num[::-1]), list(self.den[::-1]))


@dataclass(frozen=True)
class ClosedLoop(StepMethods):
    """The ideal continuous loop of one controller: H, Z and a noise sensitivity per used sensor.

    A :class:`Loop`. Its metrics are exact where they can be: stability by
    Routh-Hurwitz and passivity by :func:`~sea_tune.exact.passivity.certify`
    on the closed loop rebuilt in rational arithmetic, the bandwidth and the
    peaks from polynomial roots.
    """

    controller: Controller
    gains: Gains
    H: Rational
    Z: Rational
    T: dict[str, Rational]
    polys: ClosedLoopPolys
    plant: Plant
    #: the plant the controller's law is built with (``plant`` unless the plant carries a model error)
    law_plant: Plant | None = None
    model: ClassVar[str] = "ideal"
    valid_below_hz: ClassVar[float] = math.inf
    figures_found_by: ClassVar[str] = "roots"

    def tf(self, which: str) -> control.TransferFunction:
        """Export ``"H"``, ``"Z"`` or ``"T_<sensor>"`` as a :class:`control.TransferFunction`."""
        if which == "H":
            return self.H.tf()
        if which == "Z":
            return self.Z.tf()
        if which.startswith("T_") and which[2:] in self.T:
            return self.T[which[2:]].tf()
        valid = ["H", "Z"] + [f"T_{s}" for s in self.T]
        raise ParameterError(f"unknown transfer function {which!r}; valid are {valid}")

    @cached_property
    def step_system(self) -> StepSystem:
        """H's step response, exact at every time (:func:`~sea_tune.analysis.step_systems.ideal_system`)."""
        return ideal_system(self.polys.h_num, self.polys.h_den, self.H.dc_gain)

    @cached_property
    def step_parts(self) -> StepParts:
        """:attr:`step_system` in exact rationals, for :func:`~sea_tune.analysis.step_proof.prove_step`."""
        return ideal_parts(self._exact.h_num, self._exact.h_den, self.step_system)

    @cached_property
    def _exact(self) -> ClosedLoopPolys:
        """The closed loop rebuilt in rational arithmetic from the parameter values (for the exact tests)."""
        return self.controller.closed_loop(self.plant, self.gains, exact=True, model=self.law_plant or self.plant)

    @cached_property
    def stable(self) -> bool:
        """Exactly stable: ``char`` and H's denominator ``Lf * char`` Hurwitz (Routh, rational arithmetic)."""
        ex = self._exact
        return is_hurwitz(ex.char) and is_hurwitz(ex.h_den)

    def poles(self) -> np.ndarray:
        """Closed-loop poles (of H), rad/s, floating point."""
        return self.H.poles()

    def margins(self) -> Margins:
        """Delay, gain and phase margins of the continuous loop broken at the motor torque.

        ``L(s) = (k N_tau + s N_qdot) / (L_law P)``, on a dense grid from 1 mHz to 100 kHz.
        """
        w = TWO_PI * np.logspace(-3, 5, 8000)
        return margins_from_loop(w, self.loop_gain(w), self.stable)

    def loop_gain(self, w: np.ndarray) -> np.ndarray:
        """The loop gain broken at the motor torque, ``(char - L P) / (L P)``, at ``w`` rad/s (complex)."""
        lp = list(self.polys.open_den)
        return Rational.of([c - (lp[i] if i < len(lp) else 0.0) for i, c in enumerate(self.polys.char)], lp)(w)

    def bandwidth_hz(self) -> float:
        """-3 dB bandwidth of H, Hz, from the roots of its crossing polynomial; nan if the loop is unstable."""
        return metrics.bandwidth(self.H) / TWO_PI if self.stable else math.nan

    def checked_bandwidth_hz(self) -> tuple[float, str]:
        """``(bandwidth_hz(), "roots")``: found from every real root of the crossing polynomial, no grid."""
        return self.bandwidth_hz(), "roots"

    def peak_db(self) -> float:
        """Resonance peak of H over every frequency, dB; nan if the loop is unstable."""
        return metrics.resonance_peak_db(self.H) if self.stable else math.nan

    def peak_gain(self, response: Response) -> tuple[float, float]:
        """Maximum of ``|response(jw)|`` over ``w >= 0`` and where, rad/s (exact extrema of a rational function)."""
        return metrics.peak_gain(response)

    def noise_rms(self, band_hz: tuple[float, float], sigmas: Mapping[str, float]) -> dict[str, float]:
        """Each sensor's RMS noise torque, N m, from white noise of std ``sigmas[sensor]`` flat over ``band_hz`` (Hz).

        By adaptive quadrature (:func:`~sea_tune.analysis.metrics.noise_rms`).
        """
        return {s: metrics.noise_rms(t, sigmas[s], band_hz) for s, t in self.T.items()}

    def passivity(self) -> PassivityCertificate:
        """The exact passivity certificate of Z, on every frequency (:func:`certify_controller`)."""
        return self._certificate

    @cached_property
    def _certificate(self) -> PassivityCertificate:
        ex = self._exact
        return certify(ex.z_num, ex.char)

    def log_grid_hz(self, n: int = 500) -> np.ndarray:
        """``n`` log-spaced frequencies, Hz, from 0.01 Hz to :data:`IDEAL_GRID_TOP_HZ`."""
        return np.logspace(-2, math.log10(IDEAL_GRID_TOP_HZ), n)

    def response(self, f_hz: Any = None) -> FrequencyResponse:
        """H, Z and every T at ``f_hz`` (Hz; default :meth:`log_grid_hz`)."""
        f = self.log_grid_hz() if f_hz is None else as_frequencies_hz(f_hz)
        w = TWO_PI * f
        return FrequencyResponse(f, self.H(w), self.Z(w), {s: t(w) for s, t in self.T.items()},
                                 name=self.controller.name, model=self.model)


def build_closed_loop(controller: Controller | str, problem: Problem, gains: Gains) -> ClosedLoop:
    """Build the numeric closed loop of ``controller`` with ``gains`` on ``problem``'s plant.

    :func:`sea_tune.closed_loop` (in :mod:`sea_tune.design.rules`) fills in
    the paper's analytic gains when none are given.

    Parameters
    ----------
    controller : Controller or str
    problem : Problem
    gains : Gains
        Of the controller's gains type.
    """
    ctrl = get_controller(controller) if isinstance(controller, str) else controller
    if not isinstance(gains, ctrl.gains_type):
        raise ParameterError(
            f"{ctrl.name} takes {ctrl.gains_type.__name__}, got {type(gains).__name__}"
        )
    p = ctrl.closed_loop(problem.plant, gains, model=problem.controller_plant)
    return ClosedLoop(
        controller=ctrl,
        gains=gains,
        H=Rational.of(p.h_num, p.h_den),
        Z=Rational.of(p.z_num, p.char),
        T={s: Rational.of(p.t_num[s], p.char) for s in ctrl.sensors},
        polys=p,
        plant=problem.plant,
        law_plant=problem.law_plant,
    )


def certify_controller(controller: Controller, plant: Plant, gains: Gains, *, margin: bool = True) -> PassivityCertificate:
    """Exact passivity certificate of a controller's apparent impedance.

    The closed loop is built in rational arithmetic from the parameter values,
    so the verdict is exact for the model with exactly these parameters.
    ``margin=False`` skips locating min Re Z; see :func:`~sea_tune.exact.passivity.certify`.
    """
    cl = controller.closed_loop(plant, gains, exact=True)
    return certify(cl.z_num, cl.char, margin=margin)
