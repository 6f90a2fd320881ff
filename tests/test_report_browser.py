"""The report in a real browser (issue 19): headless Chromium opens ``index.html`` from disk.

The page must load with no console error, and every ``<svg>`` must have a
non-zero rendered size; a screenshot is taken (kept beside the report in
the test's temporary folder). CI installs Debian's ``chromium`` and
``chromium-driver`` (``.ci/run``), so this runs there; it skips only where
no Chromium is installed.
"""

from __future__ import annotations

import shutil

import pytest

pytest.importorskip("matplotlib")

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
DRIVER = shutil.which("chromedriver")
pytestmark = pytest.mark.skipif(not (CHROMIUM and DRIVER), reason="headless Chromium and chromedriver are not installed "
                                "(Debian: apt-get install chromium chromium-driver; .ci/run installs them)")


@pytest.fixture(scope="module")
def report_folder(tmp_path_factory, solved_cpid_default):
    import sea_tune as st

    prob, res = solved_cpid_default
    out = tmp_path_factory.mktemp("browser") / "report"
    st.report(res, out, problem=prob)
    return out


def _browser():
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--window-size=1280,1000"):
        opts.add_argument(arg)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    return webdriver.Chrome(service=Service(DRIVER), options=opts)


def test_the_page_renders_in_chromium_with_no_console_error(report_folder):
    page = report_folder / "index.html"
    driver = _browser()
    try:
        driver.get(page.as_uri())
        assert driver.execute_script("return document.readyState") == "complete"
        sizes = driver.execute_script(
            "return Array.from(document.querySelectorAll('svg')).map(s => {"
            " const r = s.getBoundingClientRect(); return [r.width, r.height]; });")
        shot = report_folder.parent / "screenshot.png"
        assert driver.get_screenshot_as_file(str(shot)) and shot.stat().st_size > 10_000
        logs = driver.get_log("browser")
        title = driver.title
    finally:
        driver.quit()
    assert len(sizes) == 6 and all(w > 100 and h > 100 for w, h in sizes), sizes
    errors = [e for e in logs if e.get("level") in ("SEVERE", "ERROR")]
    assert not errors, errors
    assert title.startswith("sea_tune report: tuning")
