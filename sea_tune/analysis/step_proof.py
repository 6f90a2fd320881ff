"""A proved bound on a loop's step response: overshoot at most a bound, settled within a time (:func:`prove_step`).

The loop's step response is a :class:`~sea_tune.analysis.step.StepSystem`:
knots ``X_{k+1} = M X_k + v`` and, between knots, an explicit function of
time. Its exact counterpart (:class:`~sea_tune.analysis.step_systems.StepParts`:
the law and the plant in exact rationals) is evaluated in ball arithmetic
(python-flint's arb; ``exp(Ac s)`` by ``arb_mat.exp``), and the float
trajectory is given rigorous error bars:

1. **A norm the loop contracts.** With the complex Schur form of the float
   ``M = U R U*`` and a diagonal scaling ``S``, ``T = U S`` makes
   ``N = T^-1 M T`` nearly diagonal. ``q >= ||N||_inf`` is bounded in ball
   arithmetic (``T^-1`` enclosed by ``acb_mat.inv``); ``q < 1`` proves the
   loop stable, and ``||x||_T = ||T^-1 x||_inf`` shrinks by ``q`` a knot.
2. **The trajectory.** The float knots ``x~_k`` leave residuals
   ``r_k = M x~_k + v - x~_{k+1}``, enclosed in ball arithmetic; the error
   ``e_k = x_k - x~_k`` obeys ``e_{k+1} = M e_k + r_k``, so
   ``||e_k||_T <= ||e_0||_T + max ||r||_T / (1 - q) = E``.
3. **At the sub-grid points** ``s_j = j h / m`` of every interval the torque is
   ``c_j . x_k + d_j`` with ``c_j, d_j`` enclosed in ball arithmetic; the float
   products get the standard rounding bound ``gamma_n |c||x|`` (Higham, Thm 3.5),
   and ``|c_j e_k| <= ||c_j T||_1 E``.
4. **Between sub-grid points** ``y'' = Cc Ac exp(Ac s) w_k`` with ``w_k`` linear
   in the knot state; ``K_k >= |y''|`` on the interval (``exp`` of a ball of
   ``s``) gives ``max y <= max(y_j, y_{j+1}) + K_k (h/m)^2 / 8`` on each cell.
   Intervals where that is not enough are done again on a 16x finer sub-grid.
5. **Beyond the horizon** ``|y - y_ss| <= sup_s ||c(s) T||_1 ||x_N - x_ss||_T``
   (the state contracts in the T-norm), plus the equilibrium's own rounding.

The figures of the proof (horizon, tail bound, the bounds at the samples and
between them) are in the :class:`StepProof` it returns; a proof that cannot
close says why (``not_certified``).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from .. import _validate as v
from .._io import json_safe
from .step import MAX_KNOTS, StepSystem, check_settling_band
from .step_systems import StepParts

__all__ = ["StepProof", "prove_level", "prove_step"]

#: sub-grid cells per knot interval, and the finer sub-grid of the intervals that need it
CELLS, FINE_CELLS = 64, 1024
#: working precision of the ball arithmetic, bits
PREC = 256
#: unit roundoff of float64
U = 2.0**-53


@dataclass(frozen=True)
class StepProof:
    """The verdict on a step-response bound, and the figures of its proof.

    Attributes
    ----------
    certified : bool
        Every asked bound is proved.
    verdict : str
        ``"certified"`` or ``"not_certified"``.
    reason : str
        One line: what was proved, or why not.
    overshoot_bound_pct : float
        The bound asked, %.
    overshoot_upper_pct, overshoot_lower_pct : float
        The true overshoot lies between these (proved), %.
    settling_time_ms : float or None
        The settling time asked to be proved (``None``: not asked), ms.
    settling_band : float
    settling_upper : float or None
        Proved bound of ``|y - y_ss| / y_ss`` from ``settling_time_ms`` on.
    steady_state_value : float
        ``y_ss`` (midpoint of its ball).
    max_at_samples : float
        Proved upper bound of the torque at the knots (samples).
    inter_sample_bound : float
        Proved upper bound of the torque between the knots, within the horizon.
    tail_bound : float
        Proved bound of ``|y - y_ss|`` after the horizon.
    horizon_ms : float
    contraction : float
        ``q``: the loop's proved contraction factor per knot in the proof's norm.
    trajectory_error : float
        ``E``: proved bound of the float trajectory's error in that norm.
    """

    certified: bool
    verdict: str
    reason: str
    overshoot_bound_pct: float
    overshoot_upper_pct: float
    overshoot_lower_pct: float
    settling_time_ms: float | None
    settling_band: float
    settling_upper: float | None
    steady_state_value: float
    max_at_samples: float
    inter_sample_bound: float
    tail_bound: float
    horizon_ms: float
    contraction: float
    trajectory_error: float

    @property
    def slack_pct(self) -> float:
        """``bound - overshoot_upper_pct``: >= 0 when the overshoot bound is proved (percentage points)."""
        return self.overshoot_bound_pct - self.overshoot_upper_pct

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (non-finite floats become ``None``)."""
        return json_safe(asdict(self))


def _arb(x: Any) -> Any:
    from ..exact.interval import arb_of

    return arb_of(x)


def _arb_mat(a: np.ndarray) -> Any:
    import flint

    a = np.atleast_2d(a)
    return flint.arb_mat([[_arb(x) for x in row] for row in a])


def _up(x: Any) -> float:
    """An upper bound of ``|x|`` (arb or acb) as a float."""
    import flint

    up = x.abs_upper() if isinstance(x, flint.arb) else abs(x).abs_upper()
    return math.nextafter(float(up), math.inf)  # float() rounds to nearest: one step up keeps it a bound


def _row_norms_up(m: Any) -> np.ndarray:
    """Upper bounds of each row's 1-norm of an arb or acb matrix."""
    return np.array([sum(_up(m[i, j]) for j in range(m.ncols())) for i in range(m.nrows())])


def _mid(m: Any) -> np.ndarray:
    return np.array([[float(m[i, j].mid()) for j in range(m.ncols())] for i in range(m.nrows())])


def _rad(m: Any) -> np.ndarray:
    return np.array([[float(m[i, j].rad()) for j in range(m.ncols())] for i in range(m.nrows())])


@dataclass(frozen=True, eq=False)
class _Exact:
    """The ball-arithmetic side: M, v, T and T^-1, the contraction q, the steady state."""

    parts: StepParts
    M: Any
    v: Any
    T: Any
    Tinv: Any
    q: float
    xss: Any
    yss: Any
    aug: Any  # the continuous part's augmented matrix [[Ac, Bc], [0, 0]] as arb_mat
    p: int
    F: Any  # the held input u = F X + g: a 1 x n arb_mat and an arb
    g: Any


def _exact_side(parts: StepParts, sys: StepSystem) -> _Exact:
    import flint
    from scipy.linalg import matrix_balance, schur

    p = parts.Ac.shape[0]
    aug = flint.arb_mat(p + 1, p + 1)
    for i in range(p):
        for j in range(p):
            aug[i, j] = _arb(parts.Ac[i, j])
        aug[i, p] = _arb(parts.Bc[i])
    e = (aug * _arb(parts.h)).exp()
    zero = flint.arb(0)
    phi = np.array([[e[i, j] for j in range(p)] for i in range(p)], dtype=object)
    gam = np.array([e[i, p] for i in range(p)], dtype=object)
    sm = parts.assemble(phi, gam, zero, _arb)
    n = sm.M.shape[0]
    m_arb = flint.arb_mat([[flint.arb(x) for x in row] for row in sm.M])
    v_arb = flint.arb_mat([[flint.arb(x)] for x in sm.v])
    bal, dbal = matrix_balance(sys.M, permute=False)  # a diagonal similarity first: the entries span 1e-7 to 1e5
    r, u = schur(bal.astype(complex), output="complex")
    t = dbal @ u @ np.diag(_scaling(r))
    t_acb = flint.acb_mat([[flint.acb(complex(x).real, complex(x).imag) for x in row] for row in t])
    tinv = t_acb.inv()
    q = float(max(_row_norms_up(tinv * flint.acb_mat(m_arb) * t_acb))) if n else 0.0
    xss = (_arb_mat(np.eye(n)) - m_arb).solve(v_arb) if n else v_arb
    P = _arb_mat(parts.P)
    F = flint.arb_mat([[flint.arb(x) for x in sm.F]])
    u_ss = (F * xss)[0, 0] + flint.arb(sm.g)
    cc = flint.arb_mat([[_arb(x) for x in parts.Cc]])
    yss = (cc * P * xss)[0, 0] + _arb(parts.Dc) * u_ss
    return _Exact(parts, m_arb, v_arb, t_acb, tinv, q, xss, yss, aug, p, F, flint.arb(sm.g))


def _scaling(r: np.ndarray) -> np.ndarray:
    """Diagonal ``S`` (as a vector) with every row of ``S^-1 R S`` summing to at most ``(1 + rho) / 2`` in modulus.

    ``R`` upper triangular (a Schur form): from the last row up, ``s_i`` is the least that brings row i's
    off-diagonal part, ``sum_{j>i} |R_ij| s_j / s_i``, within its slack ``(1 + rho)/2 - |R_ii|``.
    """
    n = r.shape[0]
    rho = np.abs(np.diag(r))
    target = 0.5 * (1.0 + float(rho.max())) if n else 0.0
    s = np.ones(n)
    for i in range(n - 2, -1, -1):
        off = float(np.abs(r[i, i + 1:]) @ s[i + 1:])
        s[i] = max(off / (target - rho[i]), s[i + 1] * 1e-3) * 1.0001 if off > 0 else s[i + 1]
    return s / s.max()  # T = U diag(s): N = diag(1/s) R diag(s), N_ij = R_ij s_j / s_i


def _coefficients(ex: _Exact, sm_F: Any, sm_g: Any, s: Any) -> tuple[Any, Any]:
    """``c(s)`` (1 x n arb_mat) and ``d(s)`` at one ``s`` (a float, or an arb ball)."""
    import flint

    p = ex.p
    e = (ex.aug * (s if isinstance(s, flint.arb) else _arb(s))).exp()
    E = flint.arb_mat([[e[i, j] for j in range(p)] for i in range(p)])
    G = flint.arb_mat([[e[i, p]] for i in range(p)])
    cc = flint.arb_mat([[_arb(x) for x in ex.parts.Cc]])
    held = (cc * G)[0, 0] + _arb(ex.parts.Dc)
    c = cc * E * _arb_mat(ex.parts.P) + sm_F * held
    return c, held * sm_g


def prove_step(loop: Any, overshoot_pct: float, settling_time_ms: float | None = None,
               settling_band: float = 0.02) -> StepProof:
    """Prove that ``loop``'s step response overshoots by at most ``overshoot_pct`` (and settles by ``settling_time_ms``).

    Parameters
    ----------
    loop : Loop
        Either model (its ``step_system`` and exact ``step_parts``).
    overshoot_pct : float
        Upper bound of the overshoot, % of the final value (>= 0).
    settling_time_ms : float, optional
        Prove also that ``|y - y_ss| <= settling_band * y_ss`` from this time on, ms.
    settling_band : float
        In (0, 1).

    Returns
    -------
    StepProof
        ``certified`` only when every bound is proved; otherwise the reason.
    """
    bound = v.nonnegative("overshoot_pct", overshoot_pct, "an upper bound of the overshoot in %, e.g. 5")
    band = check_settling_band(settling_band)
    ts = None if settling_time_ms is None else v.nonnegative("settling_time_ms", settling_time_ms, "a time in ms")
    import flint

    sys = loop.step_system
    if not loop.stable:
        return _refused(bound, ts, band, sys, "not certified: the loop is unstable (exact test)")
    prec = flint.ctx.prec
    flint.ctx.prec = PREC  # the norm's T is ill-conditioned: 53-bit balls would swallow the contraction
    try:
        ex = _exact_side(loop.step_parts, sys)
        if not ex.q < 1.0:
            return _refused(bound, ts, band, sys, f"not certified: no contracting norm found (q = {ex.q:.6g} >= 1)")
        return _prove(loop, sys, ex, bound, ts, band)
    finally:
        flint.ctx.prec = prec


def prove_level(loop: Any, t_s: float) -> tuple[float, float, float, float] | None:
    """Proved enclosures of the step response at one time and of its final value: ``(y_lo, y_hi, yss_lo, yss_hi)``.

    The recursion ``X_{k+1} = M X_k + v`` from rest is run in ball arithmetic
    (the exact law and plant of ``loop.step_parts``, ``exp`` by ``arb_mat.exp``)
    up to the knot before ``t_s`` (s), and the torque there is ``c(s) X_k + d(s)``.
    None for an unstable loop (no final value).
    """
    import flint

    if not loop.stable:
        return None
    sys = loop.step_system
    prec = flint.ctx.prec
    flint.ctx.prec = PREC
    try:
        ex = _exact_side(loop.step_parts, sys)
        h = float(ex.parts.h)
        k = int(math.floor(t_s / h + 1e-9))
        x = flint.arb_mat(ex.M.nrows(), 1)
        for _ in range(k):
            x = ex.M * x + ex.v
        c, d = _coefficients(ex, ex.F, ex.g, max(0.0, math.nextafter(t_s - k * h, 0.0)))  # at or before t_s
        y = (c * x)[0, 0] + d
        lo = lambda b: math.nextafter(float(b.lower()), -math.inf)  # noqa: E731  float() rounds to nearest: step out
        hi = lambda b: math.nextafter(float(b.upper()), math.inf)  # noqa: E731
        return lo(y), hi(y), lo(ex.yss), hi(ex.yss)
    finally:
        flint.ctx.prec = prec


def _refused(bound: float, ts: float | None, band: float, sys: StepSystem, reason: str) -> StepProof:
    nan = math.nan
    return StepProof(False, "not_certified", reason, bound, nan, nan, ts, band, None, sys.dc_gain, nan, nan, nan, nan,
                     nan, nan)


def _sub_values(ex: _Exact, sm: Any, xs: np.ndarray, cells: int, E: float, ks: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Proved lower and upper bounds of the torque at ``cells + 1`` points of each interval ``k in ks``."""
    import flint

    h = ex.parts.h
    rows_c, rad_c, d_mid, d_rad, ct = [], [], [], [], []
    for j in range(cells + 1):
        c, d = _coefficients(ex, sm[0], sm[1], _arb(h) * j / cells)
        rows_c.append(_mid(c)[0])
        rad_c.append(_rad(c)[0])
        d_mid.append(float(d.mid()))
        d_rad.append(float(d.rad()))
        ct.append(sum(_up(x) for x in (flint.acb_mat(c) * ex.T).entries()))
    cm, cr = np.array(rows_c), np.array(rad_c)
    x = xs[ks]
    y = x @ cm.T + np.array(d_mid)
    n = xs.shape[1]
    gamma = 2 * (n + 2) * U / (1 - 2 * (n + 2) * U)  # twice gamma_(n+1): the dot product and the added d_j
    err = (np.abs(x) @ (cr + gamma * np.abs(cm)).T + np.array(d_rad) + gamma * np.abs(y)) * (1 + 1e-6)
    err = err + np.array(ct)[None, :] * E * (1 + 1e-6)
    return y - err, y + err


def _curvature(ex: _Exact, sm: Any, xs: np.ndarray, E: float) -> np.ndarray:
    """``K_k``: a proved bound of ``|y''|`` on each interval (``y'' = Cc Ac exp(Ac s) w_k``)."""
    import flint

    p, h = ex.p, ex.parts.h
    s_ball = flint.arb(_arb(h) / 2, _arb(h) / 2)  # [0, h]
    e = (ex.aug * s_ball).exp()
    E_ball = flint.arb_mat([[e[i, j] for j in range(p)] for i in range(p)])
    ac = flint.arb_mat([[_arb(x) for x in row] for row in ex.parts.Ac])
    bc = flint.arb_mat([[_arb(x)] for x in ex.parts.Bc])
    cc = flint.arb_mat([[_arb(x) for x in ex.parts.Cc]])
    g2 = np.array([_up(x) for x in (cc * ac * E_ball).entries()])  # |Cc Ac exp(Ac s)| over the interval
    wm = ac * _arb_mat(ex.parts.P) + bc * sm[0]  # w_k = wm x_k + wg
    wg = bc * sm[1]
    wmid, wrad = _mid(wm), _rad(wm)
    wg_up = np.array([_up(wg[i, 0]) for i in range(p)])
    wt = _row_norms_up(flint.acb_mat(wm) * ex.T)
    n = xs.shape[1]
    w = (np.abs(xs) @ (np.abs(wmid) + wrad + (n + 2) * U * np.abs(wmid)).T + wg_up + wt * E) * (1 + 1e-6)
    return (w @ g2) * (1 + 1e-6)


def _tail(ex: _Exact, sm: Any, x_last: np.ndarray, E: float) -> float:
    """A proved bound of ``|y - y_ss|`` for every time after the knot ``x_last``."""
    import flint

    h, p = ex.parts.h, ex.p
    s_ball = flint.arb(_arb(h) / 2, _arb(h) / 2)
    c_ball, _ = _coefficients(ex, sm[0], sm[1], s_ball)
    cT = sum(_up(x) for x in (flint.acb_mat(c_ball) * ex.T).entries())
    dev = flint.acb_mat(flint.arb_mat([[flint.arb(float(x))] for x in x_last]) - ex.xss)
    dev_t = max(_up(x) for x in (ex.Tinv * dev).entries()) + E
    # the equilibrium's rounding: c(s) x_ss + d(s) - y_ss = Cc int_0^s exp(Ac r) dr (Ac P x_ss + Bc u_ss)
    ac = flint.arb_mat([[_arb(x) for x in row] for row in ex.parts.Ac])
    bc = flint.arb_mat([[_arb(x)] for x in ex.parts.Bc])
    u_ss = (sm[0] * ex.xss)[0, 0] + sm[1]
    r_eq = ac * _arb_mat(ex.parts.P) * ex.xss + bc * u_ss
    e = (ex.aug * s_ball).exp()
    e_norm = max(_row_norms_up(flint.arb_mat([[e[i, j] for j in range(p)] for i in range(p)])))
    eq = sum(abs(float(x)) for x in ex.parts.Cc) * float(_arb(h).upper()) * e_norm * max(_up(x) for x in r_eq.entries())
    return cT * dev_t + eq * 1.01


def _trajectory_error(ex: _Exact, xs: np.ndarray) -> float:
    """``E``: proved bound of ``||x_k - x~_k||_T`` over the knots (step 2 of the module docstring)."""
    import flint

    X = flint.arb_mat([[flint.arb(float(c)) for c in col] for col in xs.T])  # n x N
    n, N = xs.shape[1], xs.shape[0]
    ones = flint.arb_mat([[flint.arb(1)] * (N - 1)])
    nxt = flint.arb_mat([[X[i, k + 1] for k in range(N - 1)] for i in range(n)])
    cur = flint.arb_mat([[X[i, k] for k in range(N - 1)] for i in range(n)])
    res = ex.Tinv * flint.acb_mat(ex.M * cur + ex.v * ones - nxt)  # the residuals in the T-norm's coordinates
    r_t = max(_up(x) for x in res.entries()) if N > 1 else 0.0
    e0 = max(_up(x) for x in (ex.Tinv * flint.acb_mat(flint.arb_mat([[X[i, 0]] for i in range(n)]))).entries())
    return (e0 + r_t / (1.0 - ex.q)) * (1 + 1e-6)


def _prove(loop: Any, sys: StepSystem, ex: _Exact, bound: float, ts: float | None, band: float) -> StepProof:
    sm = (ex.F, ex.g)
    h = float(ex.parts.h)
    n_knots = sys.horizon_knots()
    if ts is not None:
        n_knots = min(max(n_knots, int(math.ceil(1e-3 * ts / h)) + 2), MAX_KNOTS)
    xs = sys.knots(n_knots)
    E = _trajectory_error(ex, xs)
    yss_lo = math.nextafter(float(ex.yss.lower()), -math.inf)
    yss_hi = math.nextafter(float(ex.yss.upper()), math.inf)
    if not yss_lo > 0:
        return _refused(bound, ts, band, sys, "not certified: the final value is not proved positive")
    ks = np.arange(n_knots)
    lo, hi = _sub_values(ex, sm, xs, CELLS, E, ks)
    K = _curvature(ex, sm, xs, E)
    cell_up = np.maximum(hi[:, :-1], hi[:, 1:]) + (K[:, None] * (h / CELLS) ** 2 / 8)
    limit = yss_lo * (1 + bound / 100)
    redo = np.flatnonzero(cell_up.max(axis=1) > limit)
    fine_up = cell_up.max(axis=1)
    if 0 < redo.size <= 64:
        flo, fhi = _sub_values(ex, sm, xs, FINE_CELLS, E, redo)
        fine_up[redo] = (np.maximum(fhi[:, :-1], fhi[:, 1:]) + (K[redo, None] * (h / FINE_CELLS) ** 2 / 8)).max(axis=1)
        lo_best = max(float(lo.max()), float(flo.max()))
    else:
        lo_best = float(lo.max())
    tail = _tail(ex, sm, xs[-1], E)
    max_all = max(float(fine_up.max()), yss_hi + tail)
    os_up = 100.0 * (max_all / yss_lo - 1.0)
    os_lo = max(0.0, 100.0 * (lo_best / yss_hi - 1.0))
    ok_os = max_all <= limit
    settle_up, ok_ts = _settling(ts, band, h, lo, hi, K, yss_lo, yss_hi, tail)
    certified = ok_os and ok_ts
    reason = _reason(certified, bound, os_up, os_lo, ts, band, settle_up, ok_os)
    return StepProof(certified, "certified" if certified else "not_certified", reason, bound, os_up, os_lo, ts, band,
                     settle_up, float(ex.yss.mid()), float(hi[:, 0].max()), float(fine_up.max()), tail,
                     1e3 * n_knots * h, ex.q, E)


def _settling(ts: float | None, band: float, h: float, lo: np.ndarray, hi: np.ndarray, K: np.ndarray, yss_lo: float,
              yss_hi: float, tail: float) -> tuple[float | None, bool]:
    """The proved bound of ``|y - y_ss| / y_ss`` from ``ts`` (ms) on, and whether it is within ``band``."""
    if ts is None:
        return None, True
    k0 = int(math.floor(1e-3 * ts / h))
    if k0 >= lo.shape[0]:
        worst = tail
    else:
        dev = np.maximum(hi[k0:] - yss_lo, yss_hi - lo[k0:])  # |y - y_ss| at the points, proved
        cell = np.maximum(dev[:, :-1], dev[:, 1:]) + K[k0:, None] * (h / CELLS) ** 2 / 8
        j0 = min(int(math.floor((1e-3 * ts / h - k0) * CELLS)), CELLS - 1)  # the cell holding ts: from there on
        worst = max(float(cell[0, j0:].max()), float(cell[1:].max()) if cell.shape[0] > 1 else 0.0, tail)
    rel = worst / yss_lo
    return rel, rel <= band


def _reason(certified: bool, bound: float, os_up: float, os_lo: float, ts: float | None, band: float,
            settle_up: float | None, ok_os: bool) -> str:
    settle = "" if ts is None else f"; within {100 * band:g} % from {ts:g} ms on (proved deviation <= {100 * settle_up:.4g} %)"
    if certified:
        return f"certified: overshoot <= {os_up:.6g} % <= {bound:g} %{settle}"
    if not ok_os and os_lo > bound:
        return f"not certified: the overshoot is at least {os_lo:.6g} % (proved), above the bound {bound:g} %"
    if not ok_os:
        return (f"not certified: the overshoot lies in [{os_lo:.6g}, {os_up:.6g}] % and the bound {bound:g} % is inside "
                "that interval; the proof cannot close")
    return (f"not certified: the deviation from {ts:g} ms on is only bounded by {100 * settle_up:.4g} %, above the "
            f"settling band {100 * band:g} %")
