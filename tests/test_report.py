"""Reports (issue 19): the figures draw the results' own data, every axis says its unit, the page is self-contained.

The lines are read back from the matplotlib objects and compared, to 1e-12,
with three things: the subjects' responses, a loop rebuilt here from the
result's gains (an independent call of the public API), and the JSON's own
``response`` table of ``analyze(..., response=N)`` on the same grid.
"""

from __future__ import annotations

import re
import warnings

import numpy as np
import pytest

pytest.importorskip("matplotlib")

import sea_tune as st  # noqa: E402
from sea_tune.errors import OutputError, ParameterError  # noqa: E402
from sea_tune.report import style  # noqa: E402
from sea_tune.report.assemble import FIGURES, FigureBuilder, build_report, register, report_data  # noqa: E402
from sea_tune.report.data import GRID_POINTS  # noqa: E402
from sea_tune.report.folder import write_files  # noqa: E402
from sea_tune.report.studies import envelope  # noqa: E402

LOOP_FIGURES = ("bode", "impedance", "re_z", "noise", "nyquist", "step")
UNIT = re.compile(r"\(.+\)")


@pytest.fixture(scope="module")
def analysis():
    prob = st.default_problem()
    return prob, st.analyze(prob, response=GRID_POINTS)


@pytest.fixture(scope="module")
def analysis_report(analysis):
    prob, res = analysis
    return build_report(res, prob)


def lines(fig):
    """Every data line of a figure, by its id."""
    return {ln.get_gid(): ln for ax in fig.axes for ln in ax.get_lines() if ln.get_gid()}


def close(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    assert a.shape == b.shape
    np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12 * max(1.0, float(np.max(np.abs(b)))))


def test_every_figure_of_the_analysis_and_each_axis_labelled_with_a_unit(analysis_report):
    assert [f.name for f in analysis_report.figures] == list(LOOP_FIGURES)
    for f in analysis_report.figures:
        for ax in f.figure.axes:
            for label in (ax.get_xlabel(), ax.get_ylabel()):
                assert UNIT.search(label), (f.name, label)


def test_the_lines_are_the_results_responses(analysis, analysis_report):
    prob, res = analysis
    data = report_data(res, prob)
    by_fig = {f.name: lines(f.figure) for f in analysis_report.figures}
    for s, summary in zip(data.subjects, res.controllers):
        f = s.frequency_hz
        loop = st.closed_loop(summary.name, prob, st.get_controller(summary.name).gains_from_dict(summary.gains))
        r = loop.response(f)  # rebuilt here, through the public API
        h = by_fig["bode"][style.line_id("H", s.label)]
        z = by_fig["impedance"][style.line_id("Z", s.label)]
        close(h.get_xdata(), f)
        close(h.get_ydata(), np.abs(r.H))
        close(by_fig["bode"][style.line_id("H-phase", s.label)].get_ydata(), np.degrees(np.unwrap(np.angle(r.H))))
        close(z.get_ydata(), np.abs(r.Z))
        close(by_fig["impedance"][style.line_id("Z-phase", s.label)].get_ydata(), np.degrees(np.angle(r.Z)))
        # the JSON's own table of H and Z (analyze --json --response 400) on the same grid
        close(f, summary.response["frequency_hz"])
        close(h.get_ydata(), summary.response["H"]["magnitude"])
        close(z.get_ydata(), summary.response["Z"]["magnitude"])
        rz = by_fig["re_z"][style.line_id("ReZ", s.label)]
        keep = f <= rz.get_xdata()[-1]
        close(rz.get_ydata(), r.Z.real[keep])
        for sensor, t in r.T.items():
            close(by_fig["noise"][style.line_id(f"T_{sensor}", s.label)].get_ydata(), np.abs(t) * prob.sensors.sigma(sensor))
        ln = by_fig["nyquist"][style.line_id("L", s.label)]
        lg = loop.loop_gain(2 * np.pi * f)
        close(ln.get_xdata(), lg.real)
        close(ln.get_ydata(), lg.imag)
        sl = by_fig["step"][style.line_id("step", s.label)]
        y = loop.step(sl.get_xdata() * 1e-3).torque  # the step response, from the loop rebuilt here
        close(sl.get_ydata(), y)
        pk = by_fig["step"][style.line_id("peak-mark", s.label)]
        assert (pk.get_xdata()[0], pk.get_ydata()[0]) == (summary.step["peak_time_ms"], summary.step["peak"])


def test_the_marks_are_the_summaries_figures(analysis, analysis_report):
    _, res = analysis
    by_fig = {f.name: lines(f.figure) for f in analysis_report.figures}
    for s in res.controllers:
        bw = by_fig["bode"][style.line_id("bandwidth-mark", s.name)]
        assert bw.get_xdata()[0] == s.bandwidth_hz
        mz = by_fig["re_z"].get(style.line_id("min-re-z-mark", s.name))
        assert mz is not None and (mz.get_xdata()[0], mz.get_ydata()[0]) == (s.min_re_z_hz, s.min_re_z)
        first = by_fig["re_z"][style.line_id("first-nonpassive-mark", s.name)]
        assert first.get_xdata()[0] == s.first_nonpassive_hz
        gm = by_fig["nyquist"][style.line_id("gain-margin-mark", s.name)]
        assert gm.get_xdata()[0] == pytest.approx(-(10 ** (-s.margins["gain_db"] / 20)), rel=1e-15)
        for sensor, pk in s.noise_asd_peak.items():
            if pk["hz"] == 0:  # a peak at DC has no place on a log axis (the curve starts at its value)
                continue
            m = by_fig["noise"][style.line_id(f"asd-peak-mark-{sensor}", s.name)]
            assert (m.get_xdata()[0], m.get_ydata()[0]) == (pk["hz"], pk["asd"])


def test_one_colour_per_controller_in_every_figure(analysis_report, solved_cpid_default):
    prob, tuned = solved_cpid_default
    solve_report = build_report(tuned, prob)
    seen: dict[str, set[str]] = {}
    for rep in (analysis_report, solve_report):
        for f in rep.figures:
            for gid, ln in lines(f.figure).items():
                if gid.startswith(("H:", "Z:")) and "plant" not in gid:
                    name = gid.split(":", 1)[1].split("_", 1)[0]
                    seen.setdefault(name, set()).add(ln.get_color())
    assert seen["cpid"] == {style.COLOURS["cpid"]}
    assert all(len(c) == 1 for c in seen.values()), seen
    assert len({next(iter(c)) for c in seen.values()}) == len(seen)  # and no two controllers share one


def test_solve_overlays_tuned_reference_and_plant_and_lists_the_certificate(solved_cpid_default):
    prob, res = solved_cpid_default
    rep = build_report(res, prob)
    assert [f.name for f in rep.figures] == list(LOOP_FIGURES)
    for f in rep.figures:
        for ax in f.figure.axes:
            assert UNIT.search(ax.get_xlabel()) and UNIT.search(ax.get_ylabel()), f.name
    ids = lines(rep.figure("impedance"))
    assert {style.line_id("Z", "cpid (tuned, optimal)"), style.line_id("Z", "cpid (reference)"), "Z:plant"} <= set(ids)
    assert ids["Z:plant"].get_linewidth() < ids[style.line_id("Z", "cpid (tuned, optimal)")].get_linewidth()
    names = [t.name for t in rep.tables]
    assert {"summary", "outcome-cpid", "checks-cpid", "certificate-cpid"} <= set(names)
    outcome = dict(rep.tables[names.index("outcome-cpid")].rows)
    assert outcome["binding constraints"] == ", ".join(res.binding) and res.binding
    md = rep.markdown()
    assert "passivity certificate" in md and all("![" in md and f"({n}.svg)" in md for n in LOOP_FIGURES)


def test_the_page_is_self_contained(analysis_report):
    page = analysis_report.html()
    assert page.count("<svg") == len(LOOP_FIGURES)
    assert not re.search(r"https?:|ftp:|file:|//[a-z]", page, re.I), re.search(r".{40}(https?:|file:|//[a-z]).{40}", page)
    assert "<script" not in page and " src=" not in page
    assert all(h.startswith("#") for h in re.findall(r'href="([^"]*)"', page))
    ids = re.findall(r'\bid="([^"]+)"', page)
    assert len(ids) == len(set(ids)), "two elements of the page share an id"
    for ref in re.findall(r"url\(#([^)]+)\)", page):
        assert ref in ids


def test_report_api_writes_the_folder_and_the_old_call_still_summarizes(analysis, tmp_path):
    prob, res = analysis
    rep = st.report(res, tmp_path / "out", problem=prob)
    names = sorted(p.name for p in (tmp_path / "out").iterdir())
    assert names == sorted(["index.html", "report.md", *(f"{n}.{e}" for n in LOOP_FIGURES for e in ("svg", "png"))])
    assert (tmp_path / "out" / "bode.svg").read_text() == rep.svg("bode")
    fig = st.report.impedance(res, prob)
    assert type(fig).__name__ == "Figure" and fig.axes[0].get_ylabel() == "|Z| (N m s/rad)"
    with pytest.raises(ParameterError, match="draws front results, not this analysis"):
        st.report.fronts(res, prob)
    loop = st.closed_loop("pd", prob.ideal())
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        old = st.report(loop, prob.ideal())
    assert [w.category for w in caught] == [DeprecationWarning] and old.name == "pd"


def test_a_result_drawn_on_another_problem_is_refused(analysis):
    from dataclasses import replace

    prob, res = analysis
    other = replace(prob, plant=replace(prob.plant, stiffness=prob.plant.stiffness * 1.2))
    with pytest.raises(ParameterError, match="poles differ"):
        build_report(res, other)


def test_a_new_figure_is_one_registration(analysis):
    prob, res = analysis
    try:
        register(FigureBuilder("extra", "Extra", ("analysis",), lambda d: st.report.bode(d), "drawn again"))
        assert [f.name for f in build_report(res, prob).figures][-1] == "extra"
    finally:
        FIGURES.pop("extra", None)


def test_the_folder_is_written_whole_or_not_at_all(tmp_path):
    files = {"index.html": b"<html></html>", "a.svg": b"<svg/>"}
    write_files(files, tmp_path / "r")
    with pytest.raises(OutputError, match="already exists; add --force"):
        write_files(files, tmp_path / "r")
    write_files({**files, "b.svg": b"<svg/>"}, tmp_path / "r", force=True)
    assert sorted(p.name for p in (tmp_path / "r").iterdir()) == ["a.svg", "b.svg", "index.html"]
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "thesis.tex").write_text("x")
    with pytest.raises(OutputError, match="folder of other files"):
        write_files(files, tmp_path / "mine", force=True)
    assert (tmp_path / "mine" / "thesis.tex").exists()

    class Interrupting(dict):
        def items(self):
            yield "index.html", b"x"
            raise KeyboardInterrupt

    for target, force in ((tmp_path / "new", False), (tmp_path / "r", True)):
        with pytest.raises(KeyboardInterrupt):
            write_files(Interrupting(), target, force=force)
    with pytest.raises(OutputError, match="not a file name"):
        write_files({"index.html": b"x", "../escape": b"x"}, tmp_path / "new")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine", "r"]  # no partial folder, no temporary one
    assert sorted(p.name for p in (tmp_path / "r").iterdir()) == ["a.svg", "b.svg", "index.html"]  # the old one kept


def test_the_envelope_of_a_long_trace_keeps_every_extreme():
    t = np.arange(1_000_003) * 1e-3
    y = np.sin(2 * np.pi * 0.37 * t) + 0.1 * np.sin(2 * np.pi * 41.0 * t)
    te, ye = envelope(t, y, buckets=500)
    assert te.size == 1000 and np.all(np.diff(te) >= 0)
    assert ye.max() == y.max() and ye.min() == y.min()
    edges = np.linspace(0, t.size, 501).astype(int)
    for a, b in zip(edges[:-1:50], edges[1::50]):
        inside = (te >= t[a]) & (te <= t[b - 1])
        assert set(ye[inside]) == {y[a:b].min(), y[a:b].max()}
    short = np.arange(10.0)
    assert envelope(short, short)[1] is not None and envelope(short, short)[1].size == 10


def test_the_gallery_is_what_its_command_draws(tmp_path):
    """docs/gallery is regenerated by ``python -m sea_tune.report.gallery docs/gallery``, not drawn by hand."""
    from pathlib import Path

    from sea_tune.report import gallery

    docs = Path(__file__).resolve().parents[1] / "docs" / "gallery"
    want = sorted([f"analysis_{n}.svg" for n in gallery.ANALYSIS] + [f"solve_{n}.svg" for n in gallery.SOLVE])
    assert sorted(p.name for p in docs.iterdir()) == want
    rep = build_report(st.analyze(st.default_problem(), ideal=True), st.default_problem(), points=gallery.POINTS)
    import matplotlib

    for n in gallery.ANALYSIS:  # the solve's files would need a solve: the analysis's are checked
        old, new = (docs / f"analysis_{n}.svg").read_text(), rep.svg(n)
        assert set(re.findall(r'id="([^"]+)"', old)) == set(re.findall(r'id="([^"]+)"', new)), n  # the same lines
        if f"Matplotlib v{matplotlib.__version__}," in old:  # drawn by this matplotlib: byte for byte
            assert old == new, n
    assert all((docs / w).stat().st_size < 200_000 for w in want)
