"""``sea-tune serve`` (issue 20), the acceptance tier: nothing lost to a SIGKILL, a real browser, load, Dask.

Each runs a real server as a subprocess on a free loopback port with its own database.
"""

from __future__ import annotations

import asyncio
import shutil
import signal
import statistics
import subprocess
import threading
import time
from collections import Counter

import pytest
from service_server import DEFAULT_TEXT, Server, cli_json

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
DRIVER = shutil.which("chromedriver")


def _band(i: int) -> float:
    return round(0.02 + 0.001 * i, 6)


def test_sigkill_and_restart_lose_nothing(tmp_path):
    """20 analyze jobs on 2 workers; SIGKILL mid-run; a restart on the same store ends every one done, as the CLI."""
    db = tmp_path / "crash.sqlite"
    s = Server(db, "--workers", "2").start()
    jobs = [s.submit("analyze", {"controller": ["pd-dob", "cpid"], "settling_band": _band(i)}) for i in range(20)]
    s.wait(jobs[2]["id"], states=("done",))
    running = [j for j in s.client.get("/api/jobs").json() if j["state"] == "running"]
    s.signal(signal.SIGKILL)
    assert running, "no job was running at the kill"
    again = Server(db, "--workers", "2").start()
    try:
        ended = [again.wait(j["id"], timeout_s=120) for j in jobs]
        assert [j["state"] for j in ended] == ["done"] * 20
        assert "re-queued" in again.log.read_text()
        for i in (0, 7, 19) + tuple(j["id"] - jobs[0]["id"] for j in running):
            got = again.client.get(f"/api/jobs/{jobs[i]['id']}/result.json").json()
            assert got == cli_json("analyze", "--controller", "pd-dob", "cpid", "--settling-band", str(_band(i))), i
    finally:
        again.stop()


@pytest.mark.skipif(not (CHROMIUM and DRIVER), reason="headless Chromium and chromedriver are not installed")
def test_the_page_in_chromium_uploads_solves_plots_and_downloads_a_header_that_compiles(tmp_path):
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import WebDriverWait
    from test_report_browser import _browser

    problem = tmp_path / "symbitron.toml"
    problem.write_text(DEFAULT_TEXT.replace('name = "symbitron"', 'name = "<script>alert(1)</script>"'))
    downloads = tmp_path / "downloads"
    downloads.mkdir()
    s = Server(tmp_path / "page.sqlite", "--workers", "1").start()
    driver = _browser()
    try:
        driver.execute_cdp_cmd("Page.setDownloadBehavior", {"behavior": "allow", "downloadPath": str(downloads)})
        driver.get(s.url + "/")
        wait = WebDriverWait(driver, 120)
        driver.find_element(By.ID, "problem-file").send_keys(str(problem))
        driver.find_element(By.ID, "upload").click()
        wait.until(lambda d: d.find_elements(By.CSS_SELECTOR, "#problem-list tr"))
        row = driver.find_element(By.CSS_SELECTOR, "#problem-list tr")
        assert "<script>alert(1)</script>" in row.text  # shown as text, not run
        assert driver.execute_script("return document.querySelectorAll('body script').length") == 0
        driver.find_element(By.ID, "kind").send_keys("solve")
        box = driver.find_element(By.ID, "options")
        box.clear()
        box.send_keys('{"controller": "cpid"}')
        driver.find_element(By.ID, "submit").click()
        wait.until(lambda d: d.find_element(By.ID, "job-state").text == "done")
        assert driver.find_element(By.ID, "job-progress").get_attribute("value") == "1"
        wait.until(lambda d: d.find_elements(By.CSS_SELECTOR, "#fig-impedance .main-svg"))
        w, h = driver.execute_script("const r = document.querySelector('#fig-impedance .main-svg')"
                                     ".getBoundingClientRect(); return [r.width, r.height];")
        assert w > 200 and h > 200
        assert "passive" in driver.find_element(By.ID, "job-certificate").text
        driver.find_element(By.ID, "download-header").click()
        wait.until(lambda d: [p for p in downloads.iterdir() if p.suffix == ".h"])
        logs = driver.get_log("browser")
    finally:
        driver.quit()
        s.stop()
    errors = [e for e in logs if e.get("level") in ("SEVERE", "ERROR")]
    assert not errors, errors
    header = next(p for p in downloads.iterdir() if p.suffix == ".h")
    src = tmp_path / "use.c"
    src.write_text(f'#include "{header}"\nint main(void) {{ return 0; }}\n')
    out = subprocess.run(["gcc", "-std=c99", "-Wall", "-Werror", "-c", str(src), "-o", str(tmp_path / "use.o")],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr


def _rss_kb(pid: int) -> int:
    with open(f"/proc/{pid}/status") as f:
        return next(int(line.split()[1]) for line in f if line.startswith("VmRSS:"))


def test_load_200_jobs_50_pollers(tmp_path):
    """200 analyze jobs queued while 50 clients poll GET /api/jobs/{id}: all finish, p95 poll <= 50 ms, memory bounded."""
    import httpx

    s = Server(tmp_path / "load.sqlite", "--workers", "2").start()
    try:
        idle = _rss_kb(s.proc.pid)
        t0 = time.monotonic()
        ids = [s.submit("analyze", {"controller": ["pd"], "ideal": True, "settling_band": _band(i) / 10})["id"]
               for i in range(200)]
        lat: list[float] = []
        peak = [idle]
        stop = threading.Event()

        async def poller(c: httpx.AsyncClient, k: int) -> None:
            await asyncio.sleep(k * 0.01)  # 50 clients spread over the period, not 50 requests in one burst
            n = 0
            while not stop.is_set():
                a = time.perf_counter()
                assert (await c.get(f"/api/jobs/{ids[(k * 4 + n) % 200]}")).status_code == 200
                lat.append(time.perf_counter() - a)
                n += 1
                await asyncio.sleep(0.5)  # 50 clients: 100 polls a second

        async def pollers() -> None:
            limits = httpx.Limits(max_connections=50)
            async with httpx.AsyncClient(base_url=s.url, timeout=30, limits=limits) as c:
                await asyncio.gather(*(poller(c, k) for k in range(50)))

        thread = threading.Thread(target=asyncio.run, args=(pollers(),), daemon=True)  # one thread: no GIL queue
        thread.start()
        def left() -> int:  # the short lists only: the watcher must not be the load
            return sum(len(s.client.get("/api/jobs", params={"state": st}).json()) for st in ("queued", "running"))

        while left():
            peak[0] = max(peak[0], _rss_kb(s.proc.pid))
            assert time.monotonic() - t0 < 150, "200 analyze jobs did not finish in time"
            time.sleep(1.0)
        stop.set()
        thread.join(30)
        states = Counter(s.client.get(f"/api/jobs/{i}").json()["state"] for i in ids)
        assert states == {"done": 200}, states
        wall = time.monotonic() - t0
    finally:
        s.stop()
    p95 = statistics.quantiles(lat, n=20)[-1] * 1000
    print(f"\nload: 200 jobs in {wall:.1f} s; {len(lat)} polls, p50 {statistics.median(lat) * 1000:.1f} ms, "
          f"p95 {p95:.1f} ms; server RSS idle {idle / 1024:.0f} MiB, peak {peak[0] / 1024:.0f} MiB")
    assert p95 <= 50.0, p95
    assert peak[0] <= 2 * idle, (idle, peak[0])  # the job processes are the fork server's children, not counted here


def test_dask_scheduler_gives_a_pareto_job_identical_to_the_local_pool(tmp_path):
    distributed = pytest.importorskip("distributed")
    from sea_tune.fronts.result import Front

    opts = {"controller": ["pd-dob"], "points": 3, "ideal": True}
    local = Server(tmp_path / "local.sqlite", "--workers", "1").start()
    try:
        jid = local.submit("pareto", opts)["id"]
        assert local.wait(jid, timeout_s=170)["state"] == "done"
        mine = local.client.get(f"/api/jobs/{jid}/result.json").json()
    finally:
        local.stop()
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        s = Server(tmp_path / "dask.sqlite", "--scheduler", cluster.scheduler_address).start()
        try:
            jid = s.submit("pareto", opts)["id"]
            job = s.wait(jid, timeout_s=170)
            assert job["state"] == "done", job
            theirs = s.client.get(f"/api/jobs/{jid}/result.json").json()
        finally:
            s.stop()
    # bit for bit, but for the wall-clock times each point records
    assert Front.from_dict(theirs).to_dict(wall_times=False) == Front.from_dict(mine).to_dict(wall_times=False)
