"""The bench's inner loop, compiled with numba: controller samples, plant sub-steps.

Imported only when a simulation runs (numba costs about a second to import);
``cache=True`` keeps the compiled code between processes. Every argument is
a flat numpy array or scalar so that numba compiles one specialisation; the
meaning of each index is set in :mod:`sea_tune.bench.plant` (``P_*``, ``C_*``)
and nowhere else.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# plant parameters (par)
P_K, P_JL, P_BL, P_KC, P_DC, P_LO, P_HI, P_TLIM = 0, 1, 2, 3, 4, 5, 6, 7
P_FC, P_FS, P_VS, P_VEPS, P_COG, P_COGN, P_RTAU, P_RQD = 8, 9, 10, 11, 12, 13, 14, 15
P_SIG_T, P_SIG_Q, P_SIG_A = 16, 17, 18
P_KV, P_KI, P_DLIM, P_REL = 19, 20, 21, 22
N_PAR = 23
# adaptation parameters (apar)
A_RHO, A_SIGMA, A_LAM, A_T = 0, 1, 2, 3
# log columns (out)
(L_TAU_K, L_TAU_MEAS, L_QD, L_QD_MEAS, L_THDD_MEAS, L_U, L_U_APPLIED, L_THETA, L_THETA_DOT,
 L_C_HAT, L_B_HAT, L_CONTACT) = range(12)
N_LOG = 12


@njit(cache=True)
def _quantise(x, res):
    if res > 0.0:
        return res * math.floor(x / res + 0.5)
    return x


@njit(cache=True)
def run_chunk(k0, n, substeps, mode, phi, gu, gc, gv0, gv1, vprof, aprof, tau_d, noise, par,
              sos, sec_start, path_in, path_gain, n_law, adapt, apar, i_ref, i_rate, i_der,
              drive, x, zs, buf, ist, ahat, dst, out):
    """Advance ``n`` controller samples from sample ``k0``; states are updated in place.

    One function on purpose, although long: it is the compiled inner loop
    (controller sample, then the plant's sub-steps) that every bench run
    spends its time in. Kept whole, numba compiles one loop body whose
    per-sample scalars stay in registers and whose arrays are passed once;
    split into ``@njit`` helpers it would hand them around per sample, and
    it was not split because that could not be shown to cost no speed.

    mode: 0 locked output, 1 prescribed output velocity, 2 free output with end stops.
    phi (3, 4, 4), gu (3, 4), gc (3, 4): sub-step propagation per contact state
    (0 none, 1 upper stop, 2 lower stop); gv0, gv1 (4,): first-order hold of
    the prescribed velocity ``vprof`` (one value per sub-step boundary).
    adapt: 0 none, 1 c_hat, 2 c_hat and b_hat, 3 frozen (adaptive terms constant).
    drive: free output only, 1 while a PI velocity loop sets ``tau_d`` (the impact's
    approach: reference ``vprof`` per sample, feed-forward in ``tau_d``, which is
    overwritten with the command) until the output reaches ``par[P_REL]``; then
    ``tau_d = 0`` for good.
    ist[0] is the delay buffer's index; ahat = [c_hat, b_hat]; dst = [drive integral, released].
    """
    k = par[P_K]
    jl, bl, kc, dc, lo, hi = par[P_JL], par[P_BL], par[P_KC], par[P_DC], par[P_LO], par[P_HI]
    tlim = par[P_TLIM]
    fc, fs, vs, veps = par[P_FC], par[P_FS], par[P_VS], par[P_VEPS]
    cog, cogn = par[P_COG], par[P_COGN]
    friction = fs > 0.0 or fc > 0.0
    n_paths = path_in.shape[0]
    nbuf = buf.shape[0]
    sig = np.zeros(3)
    xin = np.zeros(4)
    y = np.zeros(4)
    for j in range(n):
        kk = k0 + j
        # ---- measure
        tau = k * x[0]
        qd = x[1]
        fcont = 0.0
        if mode == 2:  # a contact pushes, never pulls (unilateral Kelvin-Voigt)
            if x[2] > hi:
                fcont = max(kc * (x[2] - hi) + dc * x[3], 0.0)
            elif x[2] < lo:
                fcont = min(kc * (x[2] - lo) + dc * x[3], 0.0)
            thdd = (tau - bl * x[3] - fcont) / jl
        elif mode == 1:
            thdd = aprof[kk]
        else:
            thdd = 0.0
        if drive == 1:
            if dst[1] == 0.0 and x[2] >= par[P_REL]:
                dst[1] = 1.0
            if dst[1] == 0.0:
                ev = vprof[kk] - x[3]
                dst[0] += apar[A_T] * ev
                td = tau_d[kk] + par[P_KV] * ev + par[P_KI] * dst[0]
                tau_d[kk] = min(max(td, -par[P_DLIM]), par[P_DLIM])
            else:
                tau_d[kk] = 0.0
        xin[0] = tau_d[kk]
        xin[1] = _quantise(tau, par[P_RTAU]) - par[P_SIG_T] * noise[kk, 0]
        xin[2] = _quantise(qd, par[P_RQD]) - par[P_SIG_Q] * noise[kk, 1]
        xin[3] = thdd + par[P_SIG_A] * noise[kk, 2]
        # ---- controller: each path a cascade of DF2T biquads, then its signed gain
        u = 0.0
        for p in range(n_paths):
            v = xin[path_in[p]]
            for s in range(sec_start[p], sec_start[p + 1]):
                yy = sos[s, 0] * v + zs[s, 0]
                zs[s, 0] = sos[s, 1] * v - sos[s, 3] * yy + zs[s, 1]
                zs[s, 1] = sos[s, 2] * v - sos[s, 4] * yy
                v = yy
            v = path_gain[p] * v
            if p < n_law:
                u += v
            else:
                sig[p - n_law] = v
        if adapt > 0:
            tm = xin[1]
            dtau = sig[i_der]
            u += ahat[0] * tm
            u += ahat[1] * dtau
            if adapt < 3:
                e = (dtau - sig[i_rate]) + apar[A_LAM] * (tm - sig[i_ref])
                g = apar[A_T] * apar[A_RHO]
                c_new = ahat[0] - g * (e * tm + apar[A_SIGMA] * ahat[0])
                if adapt == 2:
                    ahat[1] = ahat[1] - g * (e * dtau + apar[A_SIGMA] * ahat[1])
                ahat[0] = c_new
        # ---- delay and saturation
        if nbuf > 0:
            applied = buf[ist[0]]
            buf[ist[0]] = u
            ist[0] = (ist[0] + 1) % nbuf
        else:
            applied = u
        if applied > tlim:
            applied = tlim
        elif applied < -tlim:
            applied = -tlim
        out[kk, L_TAU_K] = tau
        out[kk, L_TAU_MEAS] = xin[1]
        out[kk, L_QD] = qd
        out[kk, L_QD_MEAS] = xin[2]
        out[kk, L_THDD_MEAS] = xin[3]
        out[kk, L_U] = u
        out[kk, L_U_APPLIED] = applied
        out[kk, L_THETA] = x[2]
        out[kk, L_THETA_DOT] = x[3]
        out[kk, L_C_HAT] = ahat[0]
        out[kk, L_B_HAT] = ahat[1]
        out[kk, L_CONTACT] = fcont
        # ---- plant: exact linear propagation per sub-step, nonlinear forces held over it
        for m in range(substeps):
            f = applied
            if friction:
                w = x[1]
                f -= (fc + (fs - fc) * math.exp(-(w / vs) * (w / vs))) * math.tanh(w / veps)
            if cog != 0.0:
                f -= cog * math.sin(cogn * (x[0] + x[2]))
            c = 0
            if mode == 2:
                if x[2] > hi and kc * (x[2] - hi) + dc * x[3] > 0.0:
                    c = 1
                elif x[2] < lo and kc * (x[2] - lo) + dc * x[3] < 0.0:
                    c = 2
            for r in range(4):
                acc = gu[c, r] * f + gc[c, r]
                for q in range(4):
                    acc += phi[c, r, q] * x[q]
                y[r] = acc
            if mode == 1:
                i = kk * substeps + m
                for r in range(4):
                    y[r] += gv0[r] * vprof[i] + gv1[r] * vprof[i + 1]
                y[3] = vprof[i + 1]
            for r in range(4):
                x[r] = y[r]
