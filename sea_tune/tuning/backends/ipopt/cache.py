"""The NLP cache a caller owns: every point of a sweep shares one CasADi NLP, rebound to its own bounds.

In the manner of cvxpy's ``solver_cache``, the cache is an object the caller
holds and passes down (:func:`sea_tune.tuning.solve.solve`'s ``nlp_cache``).
A caller that passes none gets its thread's :data:`THREAD_CACHES` entry, so
that all points of a sweep share one NLP per worker thread.
"""

from __future__ import annotations

import hashlib
import threading
from collections import OrderedDict
from collections.abc import Mapping
from typing import Any

import numpy as np

from ...formulation import Resolved
from .nlp import TunerNLP
from .settings import DEFAULT_SETTINGS, IpoptSettings


def _digest(x: Any) -> Any:
    """``x`` for :func:`structure_key`: arrays by their bytes (their repr elides), containers item by item."""
    if isinstance(x, np.ndarray):
        return ("array", x.dtype.str, x.shape, hashlib.sha256(np.ascontiguousarray(x).tobytes()).hexdigest())
    if isinstance(x, Mapping):
        return tuple((k, _digest(v)) for k, v in sorted(x.items(), key=lambda kv: str(kv[0])))
    if isinstance(x, (list, tuple)):
        return tuple(_digest(v) for v in x)
    return repr(x)


def structure_key(r: Resolved, grids: Mapping[str, np.ndarray], elastic: bool, settings: IpoptSettings = DEFAULT_SETTINGS) -> str:
    """What the NLP's graph depends on: everything in ``r`` but the constraints' bounds, the noise weight and the
    starts; and IPOPT's settings.

    Two resolved problems with the same key have the same NLP up to its
    parameters (:meth:`TunerNLP.rebind`): a front's points differ only in
    the swept bound.
    """
    cons = [(c.kind, c.name, c.a, c.b, c.sense, c.lo_hz, c.hi_hz, c.passivity_like, c.extra_a, c.extra_b, c.every_scenario, c.integral)
            for c in r.constraints]
    parts = (elastic, type(r.controller).__module__, type(r.controller).__qualname__, r.controller.name, repr(r.problem), [repr(sc.problem) for sc in r.scenarios], r.free, r.fixed, r.bounds,
             r.omega0, repr(r.reference_gains), repr(r.tracking_gains), cons, {k: np.asarray(g).size for k, g in grids.items()},
             {c.name: np.asarray(grids[c.name], float) for c in r.constraints if c.timed and c.name in grids},  # step rows: their times are the graph
             r.objective_hz, r.objective_w, r.spec.objective, r.spec.noise_weight > 0, r.penalty_hz, r.penalty_w, r.noise_ref, r.rms_hz, r.rms_w, r.stability_delta, settings)
    return hashlib.sha256(repr(_digest(parts)).encode()).hexdigest()


class NLPCache:
    """Built NLPs by :func:`structure_key`, most recently used last, at most ``size`` of them.

    A CasADi solver and its statistics are one call's at a time: a cache
    must not be shared by two threads that solve at once (a Dask worker runs
    tasks in threads; each gets its own from :data:`THREAD_CACHES`).

    Attributes
    ----------
    builds : int
        How many NLPs this cache has built (a hit rebinds one instead).
    """

    def __init__(self, size: int = 8) -> None:
        self.size = size
        self.builds = 0
        self._nlps: OrderedDict[str, TunerNLP] = OrderedDict()

    def __len__(self) -> int:
        return len(self._nlps)

    def clear(self) -> None:
        """Forget every NLP (the build count stays)."""
        self._nlps.clear()

    def nlp(self, r: Resolved, grids: Mapping[str, np.ndarray], *, elastic: bool = False,
            settings: IpoptSettings = DEFAULT_SETTINGS) -> TunerNLP:
        """The NLP of a resolved problem on ``grids`` (the elastic one to explain infeasibility).

        Built once per :func:`structure_key`; a later problem of the same
        structure gets the cached NLP rebound to its own parameters (the same
        graph and arithmetic as a fresh build, and a "constant" verdict that
        does not involve the bounds, so results do not depend on what ran
        before in the process).
        """
        key = structure_key(r, grids, elastic, settings)
        hit = self._nlps.get(key)
        if hit is not None:
            self._nlps.move_to_end(key)
            return hit.rebind(r, grids)
        nlp = TunerNLP(r, grids, elastic=elastic, settings=settings)
        self.builds += 1
        self._nlps[key] = nlp
        while len(self._nlps) > self.size:
            self._nlps.popitem(last=False)
        return nlp


class ThreadCaches:
    """One :class:`NLPCache` per thread id, for callers that pass none.

    Held by thread id, not in thread-local storage: CasADi objects destroyed
    in a thread's teardown crashed the interpreter at exit. A finished
    thread's id, when reused, reuses its cache.
    """

    def __init__(self) -> None:
        self._caches: dict[int, NLPCache] = {}
        self._lock = threading.Lock()

    def current(self) -> NLPCache:
        """This thread's cache."""
        with self._lock:
            return self._caches.setdefault(threading.get_ident(), NLPCache())


#: the default owner of every thread's NLP cache
THREAD_CACHES = ThreadCaches()
