"""The paper's torque controllers: their laws, written once, and their closed loops.

Every controller is a linear control law written once in a common polynomial
(RST) form,

.. math::

    L(s)\\,\\tau_m = \\frac{N_d(s)}{L_f(s)}\\tau_d - N_\\tau(s)\\tilde\\tau_k
                     - N_{\\dot q}(s)\\tilde{\\dot q} + N_{\\ddot\\theta}(s)\\tilde{\\ddot\\theta},

and :func:`closed_loop_polys` interconnects it with the plant
``P(s) tau_k = k tau_m - k (j_m s + b_m) theta_dot``. No printed closed form
is used. The law's coefficients are plain arithmetic on the gains, so the same
code takes floats or CasADi symbols (the tuner passes symbols).

Add-ons (DOB, AF) transform the law of an inner controller, so they compose
with any inner controller: ``pd-dob``, ``cpid-af``, ``fsft-af-dob`` ...

References
----------
.. [1] W. Rampeltshammer et al., "Evaluation and comparison of SEA torque
   controllers in a unified framework" (``shared/paper``), Sections 2-3.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import MISSING, dataclass, fields
from typing import Any, ClassVar

from ..errors import ParameterError, UnknownControllerError
from ..exact.poly import Poly, padd, pmul, pscale, pshift, psub
from ..exact.rational import Q, lift
from ..units import hz_to_rad
from .gains import AddonGains, CPIDGains, FSFmGains, Gains, MRACGains, TorqueFeedbackGains
from .implementation import ContinuousOps, DiscreteLaw, Implementation, Paths, SampledOps, _Ops
from .plant import Plant

# --------------------------------------------------------------------------- law


@dataclass(frozen=True)
class ControlLaw:
    """Polynomial (RST) form of a linear control law; see the module docstring.

    All fields are coefficient lists in ascending powers of s. Elements may be
    floats or CasADi symbols.
    """

    L: Poly
    Lf: Poly
    Nd: Poly
    Nt: Poly
    Nq: Poly
    Na: Poly


@dataclass(frozen=True)
class ClosedLoopPolys:
    """Closed-loop numerators and denominators, ascending coefficient lists.

    ``char`` is the characteristic polynomial ``L P + k N_tau + s N_qdot``. The
    torque transfer is ``H = h_num / (Lf * char)``; the apparent impedance and
    every noise sensitivity share the denominator ``char``. ``open_den`` is
    ``L P``, so that the loop broken at the motor torque is
    ``(char - open_den) / open_den``.
    """

    char: Poly
    h_num: Poly
    h_den: Poly
    z_num: Poly
    t_num: dict[str, Poly]
    open_den: Poly


def plant_poly(j: Any, b: Any, k: Any) -> Poly:
    """``P(s) = j s^2 + b s + k``."""
    return [k, b, j]


def char_poly(law: ControlLaw, j: Any, b: Any, k: Any) -> Poly:
    """Characteristic polynomial ``L P + k N_tau + s N_qdot`` of a law on the plant."""
    return padd(padd(pmul(law.L, plant_poly(j, b, k)), pscale(law.Nt, k)), pshift(law.Nq))


def closed_loop_polys(law: ControlLaw, j: Any, b: Any, k: Any) -> ClosedLoopPolys:
    """Interconnect a control law with the plant.

    Substituting ``q_dot = s tau_k / k + theta_dot`` and
    ``theta_ddot = s theta_dot`` into the law and the plant gives
    ``char * tau_k = k (Nd/Lf) tau_d + k N_tau eta_tau + k N_q eta_q
    + k N_a eta_a - k (L (j s + b) + N_q - s N_a) theta_dot``.

    Parameters
    ----------
    law : ControlLaw
    j, b, k : float or symbol
        Plant inertia (kg m^2), damping (N m s/rad) and stiffness (N m/rad).
    """
    char = char_poly(law, j, b, k)
    z_num = pscale(padd(psub(pmul(law.L, [b, j]), pshift(law.Na)), law.Nq), k)
    return ClosedLoopPolys(
        open_den=pmul(law.L, plant_poly(j, b, k)),
        char=char,
        h_num=pscale(law.Nd, k),
        h_den=pmul(law.Lf, char),
        z_num=z_num,
        t_num={
            "torque": pscale(law.Nt, k),
            "motor_velocity": pscale(law.Nq, k),
            "output_acceleration": pscale(law.Na, k),
        },
    )


def butterworth2(omega_q: Any) -> tuple[Poly, Poly]:
    """2nd-order Butterworth low-pass ``Q = w^2 / (s^2 + sqrt(2) w s + w^2)``; w in rad/s."""
    return [omega_q * omega_q], [omega_q * omega_q, lift(math.sqrt(2.0), omega_q) * omega_q, 1]


# ------------------------------------------------------------------ controllers


class Controller(ABC):
    """A torque controller: its law and its gains type.

    The paper's analytic tuning rules live apart, in :mod:`sea_tune.design.rules`.
    """

    name: ClassVar[str]
    description: ClassVar[str]
    gains_type: ClassVar[type[Gains]]
    #: sensors whose noise the law feeds back
    sensors: ClassVar[tuple[str, ...]] = ("torque",)

    @abstractmethod
    def law(self, plant: Plant, g: Mapping[str, Any]) -> ControlLaw:
        """Control law for gains ``g`` (a mapping; values may be CasADi symbols)."""

    @abstractmethod
    def blocks(self, plant: Plant, g: Mapping[str, Any], ops: _Ops) -> Paths:
        """The same law in block form: integrators, torque derivatives and proper filters of ``ops``.

        :class:`~sea_tune.model.implementation.SampledOps` makes it the
        controller that runs on the drive; with
        :class:`~sea_tune.model.implementation.ContinuousOps` it equals
        :meth:`law` (tested for every controller).
        """

    def gains_from_dict(self, d: Mapping[str, Any]) -> Gains:
        """Build this controller's gains from a flat dict, rejecting unknown keys."""
        names = [f.name for f in fields(self.gains_type)]  # type: ignore[arg-type]
        unknown = sorted(set(d) - set(names))
        if unknown:
            raise ParameterError(
                f"unknown gain(s) {unknown} for {self.name}; valid gains are {names}"
            )
        try:
            return self.gains_type(**d)
        except TypeError as exc:
            raise ParameterError(f"gains for {self.name}: {exc}; valid gains are {names}") from None

    #: gains the tuner frees by default
    tunable: ClassVar[tuple[str, ...]] = ("KP", "KD")

    def nest(self, flat: Mapping[str, Any]) -> dict[str, Any]:
        """The mapping :meth:`law` takes, from a flat gains dict (values may be symbols).

        Missing gains with a default in the gains type take it.
        """
        out: dict[str, Any] = {}
        for f in fields(self.gains_type):  # type: ignore[arg-type]
            if f.name in flat:
                out[f.name] = flat[f.name]
            elif f.default is not MISSING:
                out[f.name] = f.default
            else:
                raise ParameterError(f"gains for {self.name} lack {f.name!r}")
        return out

    def closed_loop(self, plant: Plant, gains: Gains, *, exact: bool = False, model: Plant | None = None) -> ClosedLoopPolys:
        """Closed-loop polynomials with numeric gains.

        With ``exact=True`` the arithmetic runs on exact rational copies of
        the (binary) parameter values, so structural cancellations are exact;
        this is what the passivity certificate uses. ``model`` is the plant
        the law is built with, when it is not ``plant`` (a model error).
        """
        g = gains_mapping(gains)
        p: Any = plant
        m: Any = plant if model is None else model
        if exact:
            g, p, m = exact_gains(g), ExactPlant(plant), ExactPlant(m)
        return closed_loop_polys(self.law(m, g), p.inertia, p.damping, p.stiffness)

    def discrete_law(self, plant: Plant, gains: Gains, impl: Implementation, *, exact: bool = False,
                     delta: bool = False) -> DiscreteLaw:
        """The controller as it runs at ``impl``'s sample rate (see :mod:`sea_tune.model.implementation`).

        With ``exact=True`` the coefficients are exact rationals of the
        parameter values and settings, for exact decisions on the discrete
        loop. With ``delta=True`` every polynomial is in ``w = z - 1``
        (the well-conditioned basis for floating point).
        """
        g = gains_mapping(gains)
        p: Any = plant
        if exact:
            g, p = exact_gains(g), ExactPlant(plant)
        ops = SampledOps(impl, exact=exact, delta=delta)
        return DiscreteLaw.from_paths(self.blocks(p, g, ops), ops.T, impl.delay_samples)

    def continuous_paths(self, plant: Plant, gains: Gains) -> Paths:
        """The block form read as the ideal continuous law (for cross-checks with :meth:`law`)."""
        return self.blocks(plant, gains_mapping(gains), ContinuousOps())

    def __repr__(self) -> str:
        return f"<controller {self.name}>"


class ExactPlant:
    """A plant whose parameters are the exact rationals of a :class:`Plant`'s floats."""

    def __init__(self, plant: Plant) -> None:
        self.inertia = Q(plant.inertia)
        self.damping = Q(plant.damping)
        self.stiffness = Q(plant.stiffness)


def exact_gains(g: Mapping[str, Any]) -> dict[str, Any]:
    """A gains mapping (nested for add-ons) with every value as its exact rational."""
    return {n: exact_gains(x) if isinstance(x, Mapping) else Q(x) for n, x in g.items()}


def gains_mapping(gains: Gains) -> dict[str, Any]:
    """Gains as a mapping for :meth:`Controller.law`; nested inner gains become mappings."""
    out: dict[str, Any] = {}
    for f in fields(gains):  # type: ignore[arg-type]
        x = getattr(gains, f.name)
        out[f.name] = gains_mapping(x) if isinstance(x, Gains) else x
    return out


class FSFt(Controller):
    """Full state feedback on torque (Albu-Schaeffer): tau_m = tau_d + K_P(tau_d - tau_k) - K_D tau_k'."""

    name = "fsft"
    description = "full state feedback on torque and torque rate"
    gains_type = TorqueFeedbackGains

    def law(self, plant: Plant, g: Mapping[str, Any]) -> ControlLaw:
        return ControlLaw(L=[1], Lf=[1], Nd=[1 + g["KP"]], Nt=[g["KP"], g["KD"]], Nq=[0], Na=[0])

    def blocks(self, plant: Plant, g: Mapping[str, Any], ops: _Ops) -> Paths:
        return Paths(d=ops.const(1 + g["KP"]), t=g["KP"] + g["KD"] * ops.deriv(), q=ops.const(0), a=ops.const(0))


class FSFm(Controller):
    """Full state feedback with motor velocity (Losey): tau_m = tau_d + K_P(tau_d - tau_k) - K_D q'."""

    name = "fsfm"
    description = "full state feedback on torque and motor velocity"
    gains_type = FSFmGains
    sensors = ("torque", "motor_velocity")

    def law(self, plant: Plant, g: Mapping[str, Any]) -> ControlLaw:
        return ControlLaw(L=[1], Lf=[1], Nd=[1 + g["KP"]], Nt=[g["KP"]], Nq=[g["KD"]], Na=[0])

    def blocks(self, plant: Plant, g: Mapping[str, Any], ops: _Ops) -> Paths:
        # motor velocity is fed back unfiltered (the paper's implementation)
        return Paths(d=ops.const(1 + g["KP"]), t=ops.const(g["KP"]), q=ops.const(g["KD"]), a=ops.const(0))


class PD(Controller):
    """PD with feed-forward (Robinson, Paine): tau_m = tau_d + K_P e + K_D e', e = tau_d - tau_k."""

    name = "pd"
    description = "PD on torque error with feed-forward"
    gains_type = TorqueFeedbackGains

    def law(self, plant: Plant, g: Mapping[str, Any]) -> ControlLaw:
        return ControlLaw(
            L=[1], Lf=[1], Nd=[1 + g["KP"], g["KD"]], Nt=[g["KP"], g["KD"]], Nq=[0], Na=[0]
        )

    def blocks(self, plant: Plant, g: Mapping[str, Any], ops: _Ops) -> Paths:
        pd = g["KP"] + g["KD"] * ops.deriv()  # on the whole error tau_d - tau_k, derivative included
        return Paths(d=1 + pd, t=pd, q=ops.const(0), a=ops.const(0))


class CascadedPID(Controller):
    """Cascaded PID (Vallery): tau_m = G_PI(G_PID(tau_d - tau_k) - q').

    ``G_PID = K_Po + K_Io/s + K_Do s`` (NOTES typo 5) and ``G_PI = K_Pi + K_Ii/s``;
    the common denominator is ``L = s^2``.
    """

    name = "cpid"
    description = "cascaded PID: outer torque PID, inner motor-velocity PI"
    gains_type = CPIDGains
    sensors = ("torque", "motor_velocity")
    tunable = ("KPo", "KIo", "KDo", "KPi", "KIi")

    def law(self, plant: Plant, g: Mapping[str, Any]) -> ControlLaw:
        pi = [g["KIi"], g["KPi"]]
        pid = [g["KIo"], g["KPo"], g["KDo"]]
        outer = pmul(pi, pid)
        return ControlLaw(L=[0, 0, 1], Lf=[1], Nd=outer, Nt=outer, Nq=pshift(pi), Na=[0])

    def blocks(self, plant: Plant, g: Mapping[str, Any], ops: _Ops) -> Paths:
        pi = g["KPi"] + g["KIi"] * ops.integ()
        pid = g["KPo"] + g["KIo"] * ops.integ() + g["KDo"] * ops.deriv()
        return Paths(d=pi * pid, t=pi * pid, q=pi, a=ops.const(0))


class MRAC(Controller):
    """Model reference adaptive control (Calanca) at converged b_hat, c_hat.

    ``tau_m = K_P (tau_d - tau_k) - K_D tau_k' + K_C H_r tau_d' + b_hat tau_k' + c_hat tau_k``
    with reference model ``H_r = w_r^2 / (s^2 + 2 zeta_r w_r s + w_r^2)``
    (NOTES typo 1: the middle term has its s).
    """

    name = "mrac"
    description = "model reference adaptive control at converged adaptation"
    gains_type = MRACGains
    tunable = ("KP", "KD", "KC")

    @staticmethod
    def reference_model(g: Mapping[str, Any]) -> tuple[Poly, Poly]:
        """The reference model ``H_r = w_r^2 / (s^2 + 2 zeta_r w_r s + w_r^2)`` as (num, den), ascending in s.

        The law's feed-forward and, in time-domain runs, the adaptation laws use it.
        """
        wr = hz_to_rad(g["reference_hz"])
        return [wr * wr], [wr * wr, 2 * g["reference_damping"] * wr, 1]

    def law(self, plant: Plant, g: Mapping[str, Any]) -> ControlLaw:
        (w2,), hr_den = self.reference_model(g)
        nd = padd(pscale(hr_den, g["KP"]), [0, g["KC"] * w2])
        nt = [g["KP"] - g["c_hat"], g["KD"] - g["b_hat"]]
        return ControlLaw(L=[1], Lf=hr_den, Nd=nd, Nt=nt, Nq=[0], Na=[0])

    def blocks(self, plant: Plant, g: Mapping[str, Any], ops: _Ops) -> Paths:
        (w2,), hr_den = self.reference_model(g)
        ff = g["KC"] * ops.filt([0, w2], hr_den)  # K_C s H_r, a proper block
        return Paths(
            d=g["KP"] + ff,
            t=(g["KP"] - g["c_hat"]) + (g["KD"] - g["b_hat"]) * ops.deriv(),
            q=ops.const(0),
            a=ops.const(0),
        )


class Addon(Controller):
    """An add-on (DOB or AF) composed with an inner controller."""

    kind: ClassVar[str]
    gains_type = AddonGains

    def __init__(self, inner: Controller) -> None:
        self.inner = inner

    @property  # type: ignore[override]
    def name(self) -> str:  # noqa: D401
        return f"{self.inner.name}-{self.kind}"

    tunable = ("alpha",)

    def _split(self, d: Mapping[str, Any]) -> tuple[Any, Any, dict[str, Any]]:
        d = dict(d)
        alpha, fhz = d.pop("alpha"), d.pop("filter_hz")
        if isinstance(self.inner, Addon):  # undo as_dict's prefixing of the nested add-on's keys
            d = {(k[len("inner_"):] if k.startswith("inner_") else k): x for k, x in d.items()}
        return alpha, fhz, d

    def nest(self, flat: Mapping[str, Any]) -> dict[str, Any]:
        missing = [key for key in ("alpha", "filter_hz") if key not in flat]
        if missing:
            raise ParameterError(f"gains for {self.name} lack {missing}")
        alpha, fhz, rest = self._split(flat)
        return {"inner": self.inner.nest(rest), "alpha": alpha, "filter_hz": fhz}

    def gains_from_dict(self, d: Mapping[str, Any]) -> Gains:
        missing = [key for key in ("alpha", "filter_hz") if key not in d]
        if missing:
            raise ParameterError(f"gains for {self.name} need {missing} besides the inner gains")
        alpha, fhz, rest = self._split(d)
        return AddonGains(inner=self.inner.gains_from_dict(rest), alpha=alpha, filter_hz=fhz)

    def inner_law(self, plant: Plant, g: Mapping[str, Any]) -> ControlLaw:
        return self.inner.law(plant, g["inner"])


class DOB(Addon):
    """Outer-loop disturbance observer around an inner controller, nominal model H_n = H_c.

    ``tau_r = (1 - a Q)^-1 (tau_d - a Q H_n^-1 tau_k)`` feeds the inner law as
    its desired torque. Substituting ``H_n^-1 = Lf char / (k Nd)`` cancels
    ``Nd`` against the inner feed-forward exactly.
    """

    kind = "dob"
    description = "outer-loop disturbance observer"

    @property
    def sensors(self) -> tuple[str, ...]:  # type: ignore[override]
        return self.inner.sensors

    def law(self, plant: Plant, g: Mapping[str, Any]) -> ControlLaw:
        i = self.inner_law(plant, g)
        j, b, k = plant.inertia, plant.damping, plant.stiffness
        alpha = g["alpha"]
        qn, qd = butterworth2(hz_to_rad(g["filter_hz"]))
        one_minus = psub(qd, pscale(qn, alpha))  # (1 - a Q) * qd
        char_i = char_poly(i, j, b, k)
        return ControlLaw(
            L=pmul(i.L, one_minus),
            Lf=i.Lf,
            Nd=pmul(i.Nd, qd),
            Nt=padd(pscale(pmul(qn, char_i), alpha / k), pmul(i.Nt, one_minus)),
            Nq=pmul(i.Nq, one_minus),
            Na=pmul(i.Na, one_minus),
        )

    def blocks(self, plant: Plant, g: Mapping[str, Any], ops: _Ops) -> Paths:
        i = self.inner.blocks(plant, g["inner"], ops)
        nominal = self.inner_law(plant, g)  # H_n: the inner controller's ideal continuous closed loop
        k, alpha = plant.stiffness, g["alpha"]
        qn, qd = butterworth2(hz_to_rad(g["filter_hz"]))
        char_n = char_poly(nominal, plant.inertia, plant.damping, k)
        f1 = ops.filt(qd, psub(qd, pscale(qn, alpha)))  # (1 - alpha Q)^-1
        f2 = ops.filt(pmul(qn, pmul(nominal.Lf, char_n)), pscale(pmul(qd, nominal.Nd), k))  # Q H_n^-1
        return Paths(d=i.d * f1, t=i.d * f1 * (alpha * f2) + i.t, q=i.q, a=i.a)


class AF(Addon):
    """Output acceleration feedback ``+ a j_m Q theta_ddot`` added to an inner controller."""

    kind = "af"
    description = "filtered output acceleration feedback"

    @property
    def sensors(self) -> tuple[str, ...]:  # type: ignore[override]
        return tuple(dict.fromkeys(self.inner.sensors + ("output_acceleration",)))

    def law(self, plant: Plant, g: Mapping[str, Any]) -> ControlLaw:
        i = self.inner_law(plant, g)
        qn, qd = butterworth2(hz_to_rad(g["filter_hz"]))
        return ControlLaw(
            L=pmul(i.L, qd),
            Lf=i.Lf,
            Nd=pmul(i.Nd, qd),
            Nt=pmul(i.Nt, qd),
            Nq=pmul(i.Nq, qd),
            Na=padd(pmul(i.Na, qd), pscale(pmul(qn, i.L), g["alpha"] * plant.inertia)),
        )

    def blocks(self, plant: Plant, g: Mapping[str, Any], ops: _Ops) -> Paths:
        i = self.inner.blocks(plant, g["inner"], ops)
        qn, qd = butterworth2(hz_to_rad(g["filter_hz"]))
        return Paths(d=i.d, t=i.t, q=i.q, a=i.a + (g["alpha"] * plant.inertia) * ops.filt(qn, qd))


BASE_CONTROLLERS: dict[str, Controller] = {c.name: c for c in (FSFt(), FSFm(), CascadedPID(), PD(), MRAC())}
ADDONS: dict[str, type[Addon]] = {"dob": DOB, "af": AF}
#: The paper's nine controllers, in its order.
PAPER_CONTROLLERS: tuple[str, ...] = ("fsft", "fsfm", "cpid", "pd", "mrac", "pd-dob", "fsft-dob", "pd-af", "fsft-af")


def get_controller(name: str) -> Controller:
    """Look up a controller by name: a base name, optionally followed by add-ons.

    ``"pd-dob"`` is a DOB around PD; ``"fsft-af-dob"`` a DOB around FSFt with AF.
    Each add-on may appear once.
    """
    if not isinstance(name, str):
        raise UnknownControllerError(f"controller name must be a string, got {name!r}")
    base, *addons = name.strip().lower().split("-")
    if base not in BASE_CONTROLLERS or any(a not in ADDONS for a in addons) or len(set(addons)) != len(addons):
        raise UnknownControllerError(
            f"unknown controller {name!r}; valid names are {', '.join(PAPER_CONTROLLERS)}, "
            f"or any of {', '.join(BASE_CONTROLLERS)} followed by add-ons "
            f"{', '.join('-' + a for a in ADDONS)} (each at most once)"
        )
    ctrl = BASE_CONTROLLERS[base]
    for a in addons:
        ctrl = ADDONS[a](ctrl)
    return ctrl


#: The registry: the paper's nine controllers by name.
CONTROLLERS: dict[str, Controller] = {n: get_controller(n) for n in PAPER_CONTROLLERS}
