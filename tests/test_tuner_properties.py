"""Property: on random plants and specs the tuner returns a certified answer or a failure status, never an exception."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as hs
from strategies import problems

import sea_tune as st
from sea_tune.status import STATUSES
from sea_tune.tuning.solve import solve
from sea_tune.tuning.spec import TuneSpec

W_DENSE = 2 * np.pi * np.concatenate([[0.0], np.logspace(-4, 5, 4001)])


@settings(derandomize=True, max_examples=30, deadline=None)
@given(
    prob=problems(),
    name=hs.sampled_from(["cpid", "fsft", "pd", "pd-dob", "fsft-af"]),
    bw_factor=hs.floats(0.7, 3.0),
    peak=hs.one_of(hs.none(), hs.floats(0.0, 3.0)),
    method=hs.sampled_from(["auto", "nlp"]),
)
def test_certified_or_failure_status(prob, name, bw_factor, peak, method):
    spec = TuneSpec(
        bandwidth_hz=prob.target.bandwidth_hz * bw_factor,
        resonance_peak_db=peak,
        method=method,
        multistart=2,
        max_cuts=4,
    )
    try:
        res = solve(prob, name, spec)
    except st.UnattainableTargetError:
        return  # the reference design itself cannot be built (a clear user error, not a solver failure)
    assert res.status in STATUSES
    if res.success:
        cl = st.closed_loop(name, prob, res.gains)
        assert np.all(cl.H.poles().real < 0)
        assert res.certificate.passive and res.report.stable
        z = cl.Z(W_DENSE)
        assert np.min(z.real / np.maximum(np.abs(z), 1e-300)) >= -1e-9
    else:
        assert res.message
