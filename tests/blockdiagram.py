"""Independent block-diagram evaluation of the SEA closed loops.

This helper re-derives every closed loop of sea_tune a second way: each block
of the block diagram (plant, controller gains, filters) is a python-control
:class:`control.TransferFunction`; at every frequency the blocks are
evaluated at ``s = j w`` and the linear interconnection equations are solved
with numpy complex linear algebra. No polynomial algebra of sea_tune is used.

Signals
-------
Unknowns (per controller level, prefixed where nested): ``tau_m``, ``qdot``,
``tau_k``, the measured signals ``tau_meas``, ``qdot_meas``, ``thdd_meas``, and
controller internals (``vref`` of the cascaded PID, ``tau_r`` of a DOB, the
inner output ``u`` of an AF add-on).

Exogenous inputs: ``tau_d``, ``theta_dot`` and the sensor noises
``eta_torque``, ``eta_motor_velocity``, ``eta_output_acceleration``.

Conventions (paper Section 2, NOTES.md):

* plant ``(j_m s + b_m) qdot = tau_m - tau_k``, ``s tau_k = k (qdot - theta_dot)``;
* ``tau_meas = tau_k - eta_tau``, ``qdot_meas = qdot - eta_qdot``,
  ``thdd_meas = s theta_dot + eta_thdd``;
* ``H = tau_k / tau_d``, ``Z = -tau_k / theta_dot``, ``T_n = tau_k / eta_n``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Union

import control
import numpy as np

SENSORS = ("torque", "motor_velocity", "output_acceleration")
EXOGENOUS = ("tau_d", "theta_dot") + tuple(f"eta_{n}" for n in SENSORS)
ADDON_KEYS = ("alpha", "filter_hz")

#: a block: a constant, a TransferFunction, or a callable w -> complex array
Block = Union[float, complex, control.TransferFunction, Callable[[np.ndarray], np.ndarray]]

S = control.tf("s")


# ----------------------------------------------------------------- blocks


def butterworth(filter_hz: float) -> control.TransferFunction:
    """Second-order Butterworth low-pass ``Q`` of the add-ons (paper Eq. butter).

    Parameters
    ----------
    filter_hz : float
        Cut-off frequency, Hz.
    """
    wq = 2.0 * math.pi * filter_hz
    return control.tf([wq**2], [1.0, math.sqrt(2.0) * wq, wq**2])


def second_order(hz: float, zeta: float) -> control.TransferFunction:
    """Reference model ``w^2 / (s^2 + 2 zeta w s + w^2)`` with ``w = 2 pi hz``."""
    w = 2.0 * math.pi * hz
    return control.tf([w**2], [1.0, 2.0 * zeta * w, w**2])


def evaluate(block: Block, w: np.ndarray) -> np.ndarray:
    """Frequency response of ``block`` at ``s = j w`` as a complex array.

    Parameters
    ----------
    block : float, complex, TransferFunction or callable
    w : ndarray
        Frequencies, rad/s.
    """
    w = np.asarray(w, float)
    if isinstance(block, control.TransferFunction):
        return np.asarray(block.horner(1j * w), complex).reshape(w.shape)
    if callable(block):
        return np.asarray(block(w), complex).reshape(w.shape)
    return np.full(w.shape, complex(block))


# ----------------------------------------------------------------- diagram


@dataclass
class Diagram:
    """A set of linear signal equations ``sum_i G_i(s) x_i = 0``.

    Each equation is a mapping from signal name to block; signals that are in
    :data:`EXOGENOUS` are inputs, all others are unknowns.
    """

    equations: list[dict[str, Block]] = field(default_factory=list)

    def eq(self, terms: Mapping[str, Block]) -> None:
        """Add the equation ``sum(block * signal) = 0``."""
        self.equations.append(dict(terms))

    def unknowns(self) -> list[str]:
        """Unknown signals, in order of first appearance."""
        out: list[str] = []
        for e in self.equations:
            out += [n for n in e if n not in EXOGENOUS and n not in out]
        return out

    def solve(self, w: np.ndarray) -> dict[str, dict[str, np.ndarray]]:
        """Transfer from every exogenous input to every unknown at ``s = j w``.

        Returns
        -------
        dict
            ``result[unknown][input]`` is a complex array over ``w``.
        """
        w = np.atleast_1d(np.asarray(w, float))
        unk = self.unknowns()
        if len(unk) != len(self.equations):
            raise ValueError(f"{len(self.equations)} equations for {len(unk)} unknowns {unk}")
        iu = {n: i for i, n in enumerate(unk)}
        ix = {n: i for i, n in enumerate(EXOGENOUS)}
        A = np.zeros((w.size, len(unk), len(unk)), complex)
        B = np.zeros((w.size, len(unk), len(EXOGENOUS)), complex)
        for r, e in enumerate(self.equations):
            for name, blk in e.items():
                val = evaluate(blk, w)
                if name in iu:
                    A[:, r, iu[name]] += val
                else:  # move inputs to the right-hand side
                    B[:, r, ix[name]] -= val
        # inputs that enter no equation get an exactly zero response
        used = np.flatnonzero(np.any(B != 0, axis=(0, 1)))
        X = np.zeros_like(B)
        X[:, :, used] = np.linalg.solve(A, B[:, :, used])
        return {u: {x: X[:, iu[u], ix[x]] for x in EXOGENOUS} for u in unk}


# -------------------------------------------------------------- controllers


def split_name(name: str) -> tuple[str, str | None]:
    """``"pd-af-dob"`` -> ``("pd-af", "dob")``; ``"pd"`` -> ``("pd", None)``."""
    for suffix in ("-dob", "-af"):
        if name.endswith(suffix):
            return name[: -len(suffix)], suffix[1:]
    return name, None


def inner_gains(gains: Mapping[str, Any]) -> Mapping[str, Any]:
    """Gains of the inner controller of an add-on.

    Accepts the nested form (``dataclasses.asdict`` of an ``AddonGains``,
    with an ``"inner"`` key) or the flat ``as_dict()`` form of a single
    add-on, in which the inner gains sit beside ``alpha`` and ``filter_hz``.
    """
    if "inner" in gains:
        return gains["inner"]
    return {k: v for k, v in gains.items() if k not in ADDON_KEYS}


def add_controller(dg: Diagram, name: str, g: Mapping[str, Any], plant: tuple[float, float, float],
                   ref: str, out: str, tag: str) -> None:
    """Add the control law of ``name`` to ``dg``: reference ``ref`` -> motor torque ``out``.

    The laws are written from the paper's Section 2 control-law equations,
    with NOTES.md's corrections (outer PID derivative is ``KDo s``).

    Parameters
    ----------
    dg : Diagram
    name : str
        Controller name, possibly with ``-dob`` / ``-af`` suffixes.
    g : mapping
        Gains of this level.
    plant : (j_m, b_m, k)
    ref, out : str
        Signal names of the reference torque and the commanded motor torque.
    tag : str
        Prefix for this level's internal signals.
    """
    j_m, b_m, k = plant
    tm, qm, am = "tau_meas", "qdot_meas", "thdd_meas"
    base, addon = split_name(name)
    if addon == "af":
        # Sec. 2.2.2: tau_m = C_X(...) + alpha j_m Q thetaddot~
        u = tag + "u"
        add_controller(dg, base, inner_gains(g), plant, ref, u, tag + "i_")
        Q = butterworth(g["filter_hz"])
        dg.eq({out: 1.0, u: -1.0, am: -g["alpha"] * j_m * Q})
    elif addon == "dob":
        # Sec. 2.2.1: (1 - alpha Q) tau_r = tau_d - alpha Q H_n^-1 tau~, H_n = H_c of X
        tr = tag + "tau_r"
        gi = inner_gains(g)
        add_controller(dg, base, gi, plant, tr, out, tag + "i_")
        Q = butterworth(g["filter_hz"])
        a = g["alpha"]
        Hn = lambda w: closed_loop(base, gi, plant, w)["H"]  # noqa: E731
        dg.eq({tr: 1 - a * Q, ref: -1.0, tm: lambda w: a * evaluate(Q, w) / Hn(w)})
    elif name == "fsft":
        # Sec. 2.1.1: tau_m = tau_d + KP (tau_d - tau~) - KD d/dt tau~
        dg.eq({out: 1.0, ref: -(1 + g["KP"]), tm: g["KP"] + g["KD"] * S})
    elif name == "fsfm":
        # Sec. 2.1.1: tau_m = tau_d + KP (tau_d - tau~) - KD qdot~
        dg.eq({out: 1.0, ref: -(1 + g["KP"]), tm: g["KP"], qm: g["KD"]})
    elif name == "cpid":
        # Sec. 2.1.2: tau_m = G_PI (G_PID (tau_d - tau~) - qdot~); vref = G_PID (tau_d - tau~)
        vref = tag + "vref"
        G_pi = g["KPi"] + g["KIi"] / S
        G_pid = g["KPo"] + g["KIo"] / S + g["KDo"] * S
        dg.eq({vref: 1.0, ref: -G_pid, tm: G_pid})
        dg.eq({out: 1.0, vref: -G_pi, qm: G_pi})
    elif name == "pd":
        # Sec. 2.1.3: tau_m = tau_d + KP (tau_d - tau~) + KD (d/dt tau_d - d/dt tau~)
        C = g["KP"] + g["KD"] * S
        dg.eq({out: 1.0, ref: -(1 + C), tm: C})
    elif name == "mrac":
        # Sec. 2.1.4: tau_m = KP (tau_d - tau~) - KD d/dt tau~ + KC H_r d/dt tau_d
        #                     + b_hat d/dt tau~ + c_hat tau~
        Hr = second_order(g["reference_hz"], g["reference_damping"])
        dg.eq({out: 1.0, ref: -(g["KP"] + g["KC"] * Hr * S),
               tm: g["KP"] + g["KD"] * S - g["b_hat"] * S - g["c_hat"]})
    else:
        raise KeyError(f"no block diagram for controller {name!r}")


def diagram(name: str, gains: Mapping[str, Any], plant: tuple[float, float, float]) -> Diagram:
    """Full closed-loop diagram: plant, sensors and the controller ``name``."""
    j_m, b_m, k = plant
    dg = Diagram()
    # plant: (j_m s + b_m) qdot = tau_m - tau_k;  s tau_k = k (qdot - theta_dot)
    dg.eq({"qdot": j_m * S + b_m, "tau_m": -1.0, "tau_k": 1.0})
    dg.eq({"tau_k": S, "qdot": -k, "theta_dot": k})
    add_controller(dg, name, gains, plant, "tau_d", "tau_m", "")
    # sensors, only those the control law reads (an unread sensor's noise then
    # enters no equation and its sensitivity is exactly zero):
    # tau~ = tau_k - eta_tau, qdot~ = qdot - eta_qdot, thetaddot~ = s theta_dot + eta_thdd
    read = {n for e in dg.equations[2:] for n in e}
    sensors = {
        "tau_meas": {"tau_meas": 1.0, "tau_k": -1.0, "eta_torque": 1.0},
        "qdot_meas": {"qdot_meas": 1.0, "qdot": -1.0, "eta_motor_velocity": 1.0},
        "thdd_meas": {"thdd_meas": 1.0, "theta_dot": -S, "eta_output_acceleration": -1.0},
    }
    for sig, eq in sensors.items():
        if sig in read:
            dg.eq(eq)
    return dg


def closed_loop(name: str, gains: Mapping[str, Any], plant: tuple[float, float, float] | Any,
                w: np.ndarray) -> dict[str, Any]:
    """Closed-loop H, Z and noise sensitivities of ``name`` at ``s = j w``.

    Parameters
    ----------
    name : str
        Controller name (``"fsft"``, ``"pd-af-dob"``, ...).
    gains : mapping
        ``gains.as_dict()`` of a sea_tune closed loop, or for nested add-ons
        ``dataclasses.asdict(gains)`` (the flat dict of a nested add-on holds
        only one ``alpha``/``filter_hz``).
    plant : (j_m, b_m, k) or sea_tune.Plant
    w : array_like
        Frequencies, rad/s.

    Returns
    -------
    dict
        ``"H"``, ``"Z"`` (complex arrays) and ``"T"``: a dict of complex arrays
        for every sensor (zero for sensors the controller does not use).
    """
    if not isinstance(plant, tuple):
        plant = (plant.inertia, plant.damping, plant.stiffness)
    res = diagram(name, gains, plant).solve(w)["tau_k"]
    return {
        "H": res["tau_d"],
        "Z": -res["theta_dot"],
        "T": {n: res[f"eta_{n}"] for n in SENSORS},
    }


# ------------------------------------------- python-control feedback() check


def feedback_loops(name: str, gains: Mapping[str, Any], plant: tuple[float, float, float]) -> dict[str, control.TransferFunction]:
    """H, Z and T of the single-loop controllers built with ``control.feedback``.

    For ``fsft``, ``pd`` and ``fsfm`` the loop is one torque feedback
    ``C_fb`` around the plant (for fsfm an inner velocity loop first). Only
    python-control's own series/feedback algebra is used.
    """
    j_m, b_m, k = plant
    # plant from tau_m (theta fixed) to qdot, and tau_k = (k/s) (qdot - theta_dot)
    M = control.tf([1.0], [j_m, b_m])            # qdot = M (tau_m - tau_k)
    Ks = control.tf([k], [1.0, 0.0])              # tau_k = Ks (qdot - theta_dot)
    out: dict[str, control.TransferFunction] = {}
    if name in ("fsft", "pd"):
        Cfb = gains["KP"] + gains["KD"] * S       # acts on -tau~
        Cff = 1 + gains["KP"] + (gains["KD"] * S if name == "pd" else 0)
        P = control.feedback(M * Ks, 1)           # tau_m -> tau_k, theta_dot = 0
        L = control.feedback(P, Cfb)
        out["H"] = Cff * L
        out["T_torque"] = Cfb * L
        # theta_dot -> tau_k: -Ks with the loop tau_k -> -(1 + Cfb) -> M -> Ks
        out["Z"] = control.feedback(Ks, M * (1 + Cfb))
    elif name == "fsfm":
        Mv = control.feedback(M, gains["KD"])     # velocity loop: tau_m' -> qdot
        P = control.feedback(Mv * Ks, 1)
        L = control.feedback(P, gains["KP"])
        out["H"] = (1 + gains["KP"]) * L
        out["T_torque"] = gains["KP"] * L
        out["T_motor_velocity"] = gains["KD"] * L
        out["Z"] = control.feedback(Ks, Mv * (1 + gains["KP"]))
    else:
        raise KeyError(name)
    return out
