"""``sea-tune serve`` (issue 20), the fast tier: the API through httpx against a real running server.

The long runs (SIGKILL and restart with 20 jobs, the load test, the browser, Dask) are in
tests/test_service_acceptance.py, in the acceptance tier.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import threading
import time

import pytest
from service_server import DEFAULT_TEXT, Server, cli_json

XSS = "<script>alert(1)</script>"


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    s = Server(tmp_path_factory.mktemp("serve") / "jobs.sqlite", "--workers", "1").start()
    yield s
    s.stop()


def test_problems_upload_list_read(server):
    r = server.client.post("/api/problems", json={"text": DEFAULT_TEXT})
    assert r.status_code == 201 and r.json()["name"] == "symbitron"
    pid = r.json()["id"]
    again = server.client.post("/api/problems", json={"text": DEFAULT_TEXT}).json()
    assert again["id"] == pid and again["new"] is False
    assert pid in [p["id"] for p in server.client.get("/api/problems").json()]
    detail = server.client.get(f"/api/problems/{pid}").json()
    assert detail["parameters"]["plant"]["stiffness"] == 1535.0 and detail["text"] == DEFAULT_TEXT


def test_a_malformed_problem_is_a_422_with_the_cli_message(server, tmp_path):
    bad = DEFAULT_TEXT.replace("stiffness = 1535.0", "stiffness = -1535.0")
    r = server.client.post("/api/problems", json={"text": bad})
    assert r.status_code == 422 and r.json()["status"] == "error"
    f = tmp_path / "bad.toml"
    f.write_text(bad)
    cli = subprocess.run([sys.executable, "-m", "sea_tune.cli", "analyze", "--problem", str(f)], capture_output=True,
                         text=True, timeout=60)
    assert cli.returncode == 2
    said = cli.stderr.strip().removeprefix("sea-tune analyze: error: ").replace(str(f), "problem")
    assert r.json()["message"] == said, (r.json(), cli.stderr)
    assert "Traceback" not in r.text
    r = server.client.post("/api/jobs", json={"kind": "analyze", "problem": "name = [", "options": {}})
    assert r.status_code == 422 and "not valid TOML" in r.json()["message"]


def test_unknown_ids_are_404_and_bad_requests_422(server):
    for path in ("/api/jobs/999999", "/api/jobs/999999/result.json", "/api/jobs/999999/export.h",
                 "/jobs/999999/report/", "/api/problems/999999", "/api/jobs/999999/events"):
        r = server.client.get(path)
        assert r.status_code == 404 and r.json() == {"status": "error", "message": r.json()["message"]}, path
    assert server.client.delete("/api/jobs/999999").status_code == 404
    r = server.client.post("/api/jobs", json={"kind": "analyze", "problem": 999999, "options": {}})
    assert r.status_code == 404
    r = server.client.post("/api/jobs", json={"kind": "analyse", "problem": 1, "options": {}})
    assert r.status_code == 422 and r.json()["status"] == "error" and "kind" in r.json()["message"]
    r = server.client.post("/api/jobs", json={"kind": "solve", "problem": DEFAULT_TEXT, "options": {"contoller": "x"}})
    assert r.status_code == 422 and "contoller" in r.json()["message"]
    r = server.client.post("/api/jobs", content=b"{not json", headers={"Content-Type": "application/json"})
    assert r.status_code == 422 and r.json()["status"] == "error"


def test_an_oversized_body_is_a_413(server):
    big = json.dumps({"text": "# " + "x" * (1 << 20)})
    r = server.client.post("/api/problems", content=big, headers={"Content-Type": "application/json"})
    assert r.status_code == 413 and r.json()["status"] == "error"

    def chunks():  # no Content-Length: counted as it streams in
        for _ in range(20):
            yield b" " * (100 << 10)

    r = server.client.post("/api/problems", content=chunks(), headers={"Content-Type": "application/json"})
    assert r.status_code == 413, r.text


def test_another_origin_may_not_change_state(server):
    r = server.client.post("/api/problems", json={"text": DEFAULT_TEXT}, headers={"Origin": "http://evil.example"})
    assert r.status_code == 403 and r.json()["status"] == "error"
    r = server.client.post("/api/problems", json={"text": DEFAULT_TEXT}, headers={"Sec-Fetch-Site": "cross-site"})
    assert r.status_code == 403
    r = server.client.post("/api/problems", json={"text": DEFAULT_TEXT}, headers={"Origin": server.url})
    assert r.status_code in (200, 201)


def test_an_analyze_job_is_the_cli_json_with_its_events(server):
    opts = {"controller": ["pd-dob"], "ideal": True}
    job = server.submit("analyze", opts)
    with server.client.stream("GET", f"/api/jobs/{job['id']}/events") as s:
        assert s.headers["content-type"].startswith("text/event-stream")
        states = [json.loads(line[5:])["state"] for line in s.iter_lines() if line.startswith("data:")]
    assert states[-1] == "done" and set(states) <= {"queued", "running", "done"}, states
    got = server.client.get(f"/api/jobs/{job['id']}/result.json").json()
    assert got == cli_json("analyze", "--controller", "pd-dob", "--ideal")
    listed = server.client.get("/api/jobs", params={"state": "done", "kind": "analyze"}).json()
    assert job["id"] in [j["id"] for j in listed] and all(j["kind"] == "analyze" for j in listed)
    r = server.client.get(f"/api/jobs/{job['id']}/export.h")
    assert r.status_code == 409 and "no C header" in r.json()["message"]


def test_the_same_solve_submitted_twice_runs_once(server):
    opts = {"controller": "pd-dob", "ideal": True}
    first = server.submit("solve", opts)
    second = server.submit("solve", opts)  # while the first is queued or running
    assert second["id"] == first["id"] and second["deduplicated"] is True and first["deduplicated"] is False
    done = server.wait(first["id"])
    third = server.submit("solve", opts)
    assert third["id"] == first["id"] and third["deduplicated"] and third["state"] == "done"
    assert done["state"] == "done" and server.client.get(f"/api/jobs/{first['id']}").json()["runs"] == 1
    assert server.client.get(f"/api/jobs/{first['id']}/result.json").json()["name"] == "pd-dob"
    other = server.submit("solve", {**opts, "seed": 7})  # other options: another job
    assert other["id"] != first["id"] and not other["deduplicated"]


def test_cancel_stops_the_worker_within_a_second(server):
    long = server.submit("pareto", {"controller": ["cpid"], "points": 30})
    queued = server.submit("analyze", {"controller": ["pd"], "ideal": True})  # waits for the one worker
    server.wait(long["id"], states=("running",))
    time.sleep(0.5)
    r = server.client.delete(f"/api/jobs/{long['id']}")
    t0 = time.monotonic()
    assert r.status_code == 200 and r.json()["state"] == "cancelled"
    server.wait(queued["id"], states=("running", "done"), timeout_s=5)
    assert time.monotonic() - t0 < 1.0  # the one slot was freed: the worker process is gone
    assert server.client.delete(f"/api/jobs/{long['id']}").status_code == 409
    assert server.client.get(f"/api/jobs/{long['id']}/result.json").status_code == 409


def test_a_script_name_is_served_as_text(server):
    text = re.sub(r'^name = ".*"$', f'name = "{XSS}"', DEFAULT_TEXT, flags=re.M)
    p = server.client.post("/api/problems", json={"text": text}).json()
    assert p["name"] == XSS
    job = server.wait(server.submit("analyze", {"controller": ["pd-dob"], "ideal": True}, p["id"])["id"])
    assert job["state"] == "done"
    html = server.client.get(f"/jobs/{job['id']}/report/").text
    assert XSS not in html and "&lt;script&gt;alert(1)&lt;/script&gt;" in html
    js = server.client.get("/static/app.js").text
    assert "innerHTML" not in js.replace("never innerHTML", "") and "outerHTML" not in js


def test_the_page_and_its_plotly_come_from_the_package(server):
    page = server.client.get("/")
    assert page.status_code == 200 and "/static/plotly.min.js" in page.text and "http" not in page.text.split("<body>")[0]
    js = server.client.get("/static/plotly.min.js")
    assert js.status_code == 200 and len(js.content) > 1_000_000
    assert server.client.get("/static/..%2Fapp.py").status_code == 404
    schema = server.client.get("/openapi.json").json()
    assert {"/api/jobs", "/api/jobs/{jid}/events", "/jobs/{jid}/report/"} <= set(schema["paths"])
    assert "JobOut" in schema["components"]["schemas"] and server.client.get("/docs").status_code == 200


def test_a_token_is_required_when_set(tmp_path):
    (tmp_path / "token").write_text("s3cret-token-0123456789\n")
    s = Server(tmp_path / "t.sqlite", "--token-file", str(tmp_path / "token"), "--workers", "1",
               token="s3cret-token-0123456789").start()
    try:
        assert s.client.get("/api/jobs").status_code == 200
        assert s.client.get("/api/jobs", headers={"Authorization": ""}).status_code == 401
        r = s.client.get("/api/jobs", headers={"Authorization": "Bearer wrong"})
        assert r.status_code == 401 and r.json()["status"] == "error"
        r = s.client.post("/api/problems", json={"text": DEFAULT_TEXT}, headers={"Authorization": ""})
        assert r.status_code == 401
        assert s.client.get("/", headers={"Authorization": ""}).status_code == 200  # the page's shell holds no data
    finally:
        s.stop()


def test_a_public_host_needs_a_token_file(tmp_path):
    out = subprocess.run([sys.executable, "-m", "sea_tune.cli", "serve", "--host", "0.0.0.0", "--db",
                          str(tmp_path / "x.sqlite")], capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and len(out.stderr.strip().splitlines()) == 1 and "--token-file" in out.stderr
    assert not (tmp_path / "x.sqlite").exists()


def test_sigterm_exits_within_2_s_and_requeues_the_running_job(tmp_path):
    s = Server(tmp_path / "term.sqlite", "--workers", "1").start()
    job = s.submit("pareto", {"controller": ["cpid"], "points": 30})
    s.wait(job["id"], states=("running",))
    time.sleep(0.5)
    took = s.signal(signal.SIGTERM)
    assert took < 2.0 and s.proc.returncode == 0, (took, s.log.read_text())
    again = Server(tmp_path / "term.sqlite", "--workers", "1").start()
    try:
        back = again.client.get(f"/api/jobs/{job['id']}").json()
        assert back["state"] in ("queued", "running") and back["runs"] >= 1
        assert "1 running job(s) re-queued" in s.log.read_text()
    finally:
        again.client.delete(f"/api/jobs/{job['id']}")
        again.stop()


def test_a_result_sent_just_before_the_process_ends_is_kept():
    """The dispatcher's race: its first look finds the pipe empty, then the job sends its result and ends; the
    result must be stored, not "the job's process ended with exit code 0" (1 of 200 load-test jobs before)."""
    from sea_tune.service.worker import Pool, _Running

    class Conn:
        def __init__(self):
            self.looks, self.sent = 0, [("done", '{"status": "ok"}')]

        def poll(self):
            self.looks += 1
            return self.looks > 1 and bool(self.sent)

        def recv(self):
            return self.sent.pop(0)

        def close(self):
            pass

    class Proc:
        exitcode = 0

        def is_alive(self):
            return False

        def join(self, timeout=None):
            pass

    class Store:
        def __init__(self):
            self.finished = []

        def finish(self, jid, state, result=None, message=None):
            self.finished.append((jid, state, result, message))

        def progress(self, jid, fraction):
            pass

    pool = Pool.__new__(Pool)  # no fork server: only the dispatcher's bookkeeping is under test
    pool.store, pool._running = Store(), {7: _Running(Proc(), Conn())}
    pool._collect()
    assert pool.store.finished == [(7, "done", '{"status": "ok"}', None)] and not pool._running


@pytest.mark.parametrize(("kind", "options"), [("solve", {"controller": "nope"}), ("analyze", {"controller": ["pd", "pd-dob-dob"]})])
def test_an_unknown_controller_is_a_422_with_the_cli_message(server, kind, options):
    """Refused at submission, with the command line's words, not queued to fail later."""
    before = len(server.client.get("/api/jobs").json())
    r = server.client.post("/api/jobs", json={"kind": kind, "problem": DEFAULT_TEXT, "options": options})
    bad = options["controller"] if isinstance(options["controller"], str) else options["controller"][-1]
    cli = subprocess.run([sys.executable, "-m", "sea_tune.cli", kind, "--controller", bad], capture_output=True, text=True)
    said = cli.stderr.strip().split("error: ", 1)[1]
    assert r.status_code == 422 and r.json() == {"status": "error", "message": said}, (r.json(), cli.stderr)
    assert len(server.client.get("/api/jobs").json()) == before


def test_a_foreign_host_is_refused_without_a_token(server):
    """DNS rebinding: another site's name resolved to 127.0.0.1 is that site's origin, not this server's."""
    for host in ("evil.example", "evil.example:8000", "127.0.0.1.evil.example", "localhost.evil.example"):
        r = server.client.get("/api/problems", headers={"Host": host})
        assert r.status_code == 403 and "Host" in r.json()["message"], host
    for host in ("localhost", f"127.0.0.1:{server.url.rsplit(':', 1)[1]}", "[::1]:80"):
        assert server.client.get("/api/problems", headers={"Host": host}).status_code == 200, host


def test_the_dispatcher_survives_an_error_and_a_wake_never_blocks(capsys):
    """A database error in one round is said and retried, not the end of the queue; a claimed job whose process
    cannot start fails with the reason; 100 000 wakes with no reader return at once."""
    from sea_tune.service import worker

    class Store:
        def __init__(self):
            self.calls, self.finished = 0, []

        def claim(self):
            self.calls += 1
            if self.calls == 1:
                raise RuntimeError("database is locked")
            return {"id": 3, "kind": "analyze", "problem_text": "", "options": {}} if self.calls == 2 else None

        def finish(self, jid, state, result=None, message=None):
            self.finished.append((jid, state, message))

    pool = worker.Pool.__new__(worker.Pool)
    pool.store, pool.workers, pool._running, pool._cancel = Store(), 1, {}, set()
    pool._lock, pool._stop = threading.Lock(), threading.Event()
    pool._wake_r, pool._wake_w = os.pipe()
    os.set_blocking(pool._wake_w, False)

    def no_fork(job):
        raise OSError(24, "Too many open files")

    pool._start = no_fork
    rounds = []
    real = pool._round

    def counted():
        rounds.append(1)
        if len(rounds) == 4:
            pool._stop.set()
        real()

    pool._round = counted
    pool._loop()
    assert pool.store.finished == [(3, "failed", "the job's process could not start: OSError: [Errno 24] Too many open files")]
    err = capsys.readouterr().err
    assert "dispatcher: RuntimeError: database is locked; retrying" in err and "OSError" in err
    t0 = time.monotonic()
    for _ in range(100_000):
        pool.wake()
    assert time.monotonic() - t0 < 5.0


def test_a_failed_begin_releases_the_write_lock(tmp_path):
    """BEGIN IMMEDIATE fails when another process holds the database's write lock past the timeout: the store says
    so, and its next write goes through once the other process lets go."""
    import sqlite3

    from sea_tune.service.storage import Store

    store = Store(tmp_path / "jobs.sqlite")
    store.add_problem("a", "x = 1")
    other = sqlite3.connect(tmp_path / "jobs.sqlite", timeout=0, isolation_level=None)
    other.execute("BEGIN IMMEDIATE")
    real = store._db

    def impatient():
        db = real()
        db.execute("PRAGMA busy_timeout = 50")
        return db

    store._db = impatient
    with pytest.raises(sqlite3.OperationalError):
        store.add_problem("b", "x = 2")
    other.execute("ROLLBACK")
    assert store._write.acquire(timeout=1.0)
    store._write.release()
    store.add_problem("c", "x = 3")


def test_a_job_past_its_time_limit_fails_and_frees_its_slot(tmp_path):
    s = Server(tmp_path / "t.sqlite", "--workers", "1", "--job-timeout", "1").start()
    try:
        long = s.submit("pareto", {"controller": ["cpid"], "points": 30})
        quick = s.submit("analyze", {"controller": ["pd"], "ideal": True})
        t0 = time.monotonic()
        got = s.wait(long["id"], timeout_s=10)
        assert got["state"] == "failed" and "job time limit of 1 s" in got["message"], got
        assert time.monotonic() - t0 < 4.0
        assert s.wait(quick["id"], timeout_s=30)["state"] == "done"
    finally:
        s.stop()


def test_a_bad_job_timeout_is_a_one_line_user_error(tmp_path):
    r = subprocess.run([sys.executable, "-m", "sea_tune.cli", "serve", "--db", str(tmp_path / "x.sqlite"), "--job-timeout", "0"],
                       capture_output=True, text=True, timeout=30)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "--job-timeout" in r.stderr
