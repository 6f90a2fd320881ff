"""Zeros and poles into second-order sections: scipy.signal.zpk2sos(pairing="nearest"), step for step.

The same floating-point operations in the same order as scipy's (1.17)
``zpk2sos``, ``_cplxreal`` and ``_single_zpksos``, so the same sections to
the last bit (``tests/test_sos.py`` checks it against scipy), without
importing ``scipy.signal``, which costs a second of every export's start-up.
Digital systems only.
"""

from __future__ import annotations

import numpy as np

__all__ = ["zpk2sos"]

_TOL = 100 * np.finfo(float).eps


def _cplxreal(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Complex elements (one per conjugate pair, positive imaginary part, pairs averaged) and real ones, sorted."""
    z = np.atleast_1d(z)
    if z.size == 0:
        return z, z
    z = z[np.lexsort((abs(z.imag), z.real))]
    real_indices = abs(z.imag) <= _TOL * abs(z)
    zr = z[real_indices].real
    if len(zr) == len(z):
        return np.array([]), zr
    z = z[~real_indices]
    zp, zn = z[z.imag > 0], z[z.imag < 0]
    if len(zp) != len(zn):
        raise ValueError("Array contains complex value with no matching conjugate.")
    same_real = np.diff(zp.real) <= _TOL * abs(zp[:-1])
    diffs = np.diff(np.concatenate(([0], same_real, [0])))
    for start, stop in zip(np.nonzero(diffs > 0)[0], np.nonzero(diffs < 0)[0] + 1):
        for chunk in (zp[start:stop], zn[start:stop]):
            chunk[...] = chunk[np.lexsort([abs(chunk.imag)])]
    if any(abs(zp - zn.conj()) > _TOL * abs(zn)):
        raise ValueError("Array contains complex value with no matching conjugate.")
    return (zp + zn.conj()) / 2, zr


def _poly(roots: list) -> np.ndarray:
    """scipy.signal._polyutils.poly (numpy.poly): real when the roots' imaginary parts are symmetric."""
    seq = np.atleast_1d(np.asarray(roots))
    if seq.shape[0] == 0:
        return np.ones(1)
    a = np.ones((1,), dtype=seq.dtype)
    one = np.ones_like(seq[0])
    for r in seq:
        a = np.convolve(a, np.stack((one, -r)), mode="full")
    if np.iscomplexobj(a):
        rr = np.asarray(seq, dtype=complex)
        if np.all(np.sort(rr.imag) == np.sort(np.conj(rr).imag)):
            a = np.real(a).copy()
    return a


def _section(z: list, p: list) -> np.ndarray:
    sos = np.zeros(6)
    b, a = _poly(z), _poly(p)
    sos[3 - len(b):3] = b
    sos[6 - len(a):6] = a
    return sos


def _nearest(fro: np.ndarray, to: complex, which: str) -> int:
    order = np.argsort(np.abs(fro - to))
    if which == "any":
        return int(order[0])
    mask = np.isreal(fro[order])
    if which == "complex":
        mask = ~mask
    return int(order[np.nonzero(mask)[0][0]])


def zpk2sos(z: np.ndarray, p: np.ndarray, k: float) -> np.ndarray:
    """Second-order sections ``[b0, b1, b2, 1, a1, a2]`` of a digital ``(z, p, k)``, scipy's "nearest" pairing."""
    z, p = np.asarray(z), np.asarray(p)
    if len(z) == len(p) == 0:
        return np.asarray([[k, 0.0, 0.0, 1.0, 0.0, 0.0]])
    p = np.concatenate((p, np.zeros(max(len(z) - len(p), 0))))
    z = np.concatenate((z, np.zeros(max(len(p) - len(z), 0))))
    n_sections = (max(len(p), len(z)) + 1) // 2
    if len(p) % 2 == 1:
        p, z = np.concatenate((p, [0.0])), np.concatenate((z, [0.0]))
    z, p = np.concatenate(_cplxreal(z)), np.concatenate(_cplxreal(p))
    worst = lambda x: np.argmin(np.abs(1 - np.abs(x)))  # noqa: E731  closest to the unit circle
    sos = np.zeros((n_sections, 6))
    for si in range(n_sections - 1, -1, -1):
        i = worst(p)
        p1, p = p[i], np.delete(p, i)
        if np.isreal(p1) and np.isreal(p).sum() == 0:
            j = _nearest(z, p1, "real")
            z1, z = z[j], np.delete(z, j)
            sos[si] = _section([z1, 0], [p1, 0])
            continue
        if len(p) + 1 == len(z) and not np.isreal(p1) and np.isreal(p).sum() == 1 and np.isreal(z).sum() == 1:
            j = _nearest(z, p1, "complex")
            z1, z = z[j], np.delete(z, j)
            sos[si] = _section([z1, z1.conj()], [p1, p1.conj()])
            continue
        if np.isreal(p1):
            preal = np.flatnonzero(np.isreal(p))
            j = preal[worst(p[preal])]
            p2, p = p[j], np.delete(p, j)
        else:
            p2 = p1.conj()
        if len(z) == 0:
            sos[si] = _section([], [p1, p2])
            continue
        j = _nearest(z, p1, "any")
        z1, z = z[j], np.delete(z, j)
        if not np.isreal(z1):
            sos[si] = _section([z1, z1.conj()], [p1, p2])
        elif len(z) > 0:
            j = _nearest(z, p1, "real")
            z2, z = z[j], np.delete(z, j)
            sos[si] = _section([z1, z2], [p1, p2])
        else:
            sos[si] = _section([z1], [p1, p2])
    sos[0][:3] *= k
    return sos
