"""Hypothesis strategies for physically sensible SEA problems, shared by the property tests."""

from __future__ import annotations

import math

from hypothesis import strategies as hs

import sea_tune as st


@hs.composite
def problems(draw: hs.DrawFn, with_cpid: bool = True) -> st.Problem:
    """Random plant (j_m, zeta_n, f_n), target and add-on filters; Vallery-feasible cpid gains."""
    j = draw(hs.floats(0.01, 5.0))
    fn = draw(hs.floats(2.0, 30.0))
    zeta_n = draw(hs.floats(0.005, 0.3))
    wn = 2 * math.pi * fn
    plant = st.Plant(inertia=j, damping=2 * zeta_n * wn * j, stiffness=j * wn * wn)
    target = st.Target(
        bandwidth_hz=fn * draw(hs.floats(1.5, 8.0)),
        damping_ratio=draw(hs.floats(0.5, 1.2)),
        damping_ratio_pd=draw(hs.floats(0.5, 1.2)),
    )
    cpid = None
    if with_cpid:
        kpi = j * draw(hs.floats(1.5, 20.0))
        kpo = draw(hs.floats(0.05, 5.0))
        cpid = st.CPIDGains(
            KPo=kpo,
            KIo=kpo * draw(hs.floats(0.01, 0.49)),
            KDo=draw(hs.floats(0.0, 0.05)),
            KPi=kpi,
            KIi=kpi * draw(hs.floats(0.01, 0.49)),
        )
    return st.Problem(
        plant=plant,
        sensors=st.Sensors(0.02, 0.002, 0.2),
        target=target,
        dob=st.AddonSpec(target.bandwidth_hz * draw(hs.floats(0.1, 1.0)), kind="dob"),
        af=st.AddonSpec(target.bandwidth_hz * draw(hs.floats(0.2, 2.0)), kind="af"),
        cpid=cpid,
        name="random",
    )
