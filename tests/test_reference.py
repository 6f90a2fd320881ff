"""The paper's nominal comparison (Section 3, Table 2) against NOTES.md's reference values.

Tolerances follow the printed digits: 4 significant digits for the gains
(``rel=5e-5``), the bandwidths within 0.1 % of 30 Hz, and the alpha values
within 1e-3 of NOTES.md's exact ones.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import pytest

import sea_tune as st

ROOT = Path(__file__).resolve().parents[1]

# NOTES.md, "Reference values: default problem"
GAINS = {
    "fsft": {"KP": 20.738, "KD": 0.16183},
    "fsfm": {"KP": 20.738, "KD": 248.40},
    "pd": {"KP": 2.7199, "KD": 0.095122},
    "mrac": {"KP": 21.738, "KD": 0.23172, "KC": 0.069890},
}
# NOTES.md, exact marginal alpha and the paper's Table 2 values
ALPHA = {
    "pd-dob": (0.6485, 0.646),
    "fsft-dob": (0.3498, 0.347),
    "pd-af": (0.8196, 0.8),
    "fsft-af": (0.49997, 0.45),
}
ANALYTIC = ("fsft", "fsfm", "pd", "mrac", "pd-dob", "fsft-dob", "pd-af", "fsft-af")


@pytest.fixture(scope="module")
def prob() -> st.Problem:
    return st.default_problem().ideal()


def test_plant_natural_frequency_and_damping(prob):
    # NOTES.md: omega_n = 6.3704 Hz, zeta_n = 0.024983
    assert prob.plant.omega_n / (2 * math.pi) == pytest.approx(6.3704, rel=5e-5)
    assert prob.plant.zeta_n == pytest.approx(0.024983, rel=5e-5)


def test_repository_copy_of_default_problem_is_the_shipped_one():
    shipped = ROOT / "sea_tune" / "problems" / "symbitron.toml"
    assert (ROOT / "problems" / "symbitron.toml").read_bytes() == shipped.read_bytes()


@pytest.mark.parametrize("name", sorted(GAINS))
def test_analytic_gains_match_notes(prob, name):
    g = st.analytic_gains(name, prob).as_dict()
    for key, ref in GAINS[name].items():
        assert g[key] == pytest.approx(ref, rel=5e-5), key


@pytest.mark.parametrize("name", ANALYTIC)
def test_analytic_tuning_reaches_30_hz(prob, name):
    rep = st.summarize(st.closed_loop(name, prob), prob)
    assert rep.bandwidth_hz == pytest.approx(30.0, rel=1e-3)
    assert rep.stable and rep.passive
    assert rep.dc_gain == pytest.approx(1.0, abs=1e-12)


def test_pd_resonance_peak(prob):
    # NOTES.md: PD resonance peak 1.175 dB
    assert st.summarize(st.closed_loop("pd", prob), prob).resonance_peak_db == pytest.approx(1.175, abs=5e-4)


def test_cascaded_pid_table2(prob):
    # NOTES.md: bandwidth 32.73 Hz, resonance peak 1.237 dB, passive with Re Z -> 0+ at w -> 0
    rep = st.summarize(st.closed_loop("cpid", prob), prob)
    assert rep.bandwidth_hz == pytest.approx(32.73, abs=5e-3)
    assert rep.resonance_peak_db == pytest.approx(1.237, abs=5e-4)
    assert rep.passive
    assert rep.min_re_z == 0.0 and rep.min_re_z_hz == 0.0
    cl = st.closed_loop("cpid", prob)
    assert cl.Z(1e-3).real[()] > 0 and abs(cl.Z(1e-3)) < 1e-2


@pytest.mark.parametrize("name", sorted(ALPHA))
def test_alpha_max_matches_notes_and_bounds_paper(prob, name):
    exact, paper = ALPHA[name]
    alpha = st.analytic_gains(name, prob).alpha
    assert alpha == pytest.approx(exact, abs=1e-3)
    assert alpha >= paper


@pytest.mark.parametrize("name", sorted(ALPHA))
@pytest.mark.parametrize("eps", [1e-3, 1e-6])
def test_alpha_max_verdict_flips_api(prob, name, eps):
    ctrl = st.get_controller(name)
    g = st.analytic_gains(ctrl, prob)
    below = dataclasses.replace(g, alpha=g.alpha - eps)
    above = dataclasses.replace(g, alpha=g.alpha + eps)
    assert st.certify_controller(ctrl, prob.plant, g).passive  # the tuned value itself is certified
    assert st.certify_controller(ctrl, prob.plant, below).passive
    assert not st.certify_controller(ctrl, prob.plant, above).passive


@pytest.mark.parametrize("name", sorted(ALPHA))
def test_alpha_max_verdict_flips_through_problem_files(prob, name, tmp_path):
    alpha = st.analytic_gains(name, prob).alpha
    kind = name.split("-")[1]
    text = (ROOT / "problems" / "symbitron.toml").read_text()
    filt = {"dob": 10.0, "af": 20.0}[kind]
    verdicts = []
    for a in (alpha - 1e-3, alpha + 1e-3):
        body = text.replace(f"[{kind}]\nfilter_hz = {filt}", f"[{kind}]\nfilter_hz = {filt}\nalpha = {a!r}")
        assert f"alpha = {a!r}" in body
        path = tmp_path / f"{name}.toml"
        path.write_text(body)
        p = st.load_problem(path).ideal()
        assert getattr(p, kind).alpha == a
        (rep,) = st.analyze(p, [name]).controllers
        assert rep.gains["alpha"] == a
        verdicts.append(rep.passive)
    assert verdicts == [True, False]


def test_unfiltered_af_limit_is_delta_zeta(prob):
    # paper Eq. (fbacc_limit): with Q = 1 the AF limit on PD/FSFt is alpha <= delta_zeta.
    # A very high filter cut-off approaches Q = 1, so alpha_max tends to delta_zeta from above.
    p = prob.plant
    for name, zeta in (("pd-af", prob.target.damping_ratio_pd), ("fsft-af", prob.target.damping_ratio)):
        ctrl = st.get_controller(name)
        inner = st.analytic_gains(ctrl.inner, prob)
        wd = math.sqrt((1 + inner.KP) * p.omega_n**2)
        delta = 1 - p.zeta_n * p.omega_n / (zeta * wd)
        a_hi = st.alpha_max(ctrl, p, inner, 1e6)
        assert a_hi == pytest.approx(delta, rel=2e-3)


def test_every_report_field_is_finite_or_documented(prob):
    res = st.analyze(prob)
    assert [r.name for r in res.controllers] == list(st.PAPER_CONTROLLERS)
    for r in res.controllers:
        d = r.to_dict()
        assert set(d["noise_rms"]) == set(st.get_controller(r.name).sensors)
        assert all(v > 0 for v in d["noise_rms"].values())
