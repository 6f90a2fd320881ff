"""A real ``sea-tune serve`` for the service tests: a subprocess on a free loopback port with its own database."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from importlib import resources
from pathlib import Path

import pytest

httpx = pytest.importorskip("httpx")
pytest.importorskip("fastapi")
pytest.importorskip("uvicorn")

DEFAULT_TEXT = resources.files("sea_tune.problems").joinpath("symbitron.toml").read_text("utf-8")
FINAL = ("done", "failed", "cancelled")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Server:
    """``sea-tune serve --db DB --port P [args]``, started and waited for; ``client`` talks to it."""

    def __init__(self, db: Path, *args: str, token: str | None = None, port: int | None = None) -> None:
        self.db, self.args, self.token = db, args, token
        self.port = port or free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.proc: subprocess.Popen | None = None
        self.log = db.with_suffix(f".{self.port}.log")

    def start(self, timeout_s: float = 30.0) -> Server:
        cmd = [sys.executable, "-m", "sea_tune.cli", "serve", "--port", str(self.port), "--db", str(self.db), *self.args]
        self._log = open(self.log, "ab")  # noqa: SIM115 - open for the server's life
        self.proc = subprocess.Popen(cmd, stdout=self._log, stderr=subprocess.STDOUT, start_new_session=True)
        headers = {"Authorization": f"Bearer {self.token}"} if self.token else {}
        self.client = httpx.Client(base_url=self.url, headers=headers, timeout=60.0)
        t0 = time.monotonic()
        while time.monotonic() - t0 < timeout_s:
            if self.proc.poll() is not None:
                raise AssertionError(f"sea-tune serve ended with {self.proc.returncode}: {self.log.read_text()}")
            try:
                self.client.get("/api/problems")
                return self
            except httpx.TransportError:
                time.sleep(0.1)
        raise AssertionError(f"sea-tune serve did not answer within {timeout_s} s: {self.log.read_text()}")

    def signal(self, sig: int) -> float:
        """Send ``sig`` and wait for the process to end; returns the seconds it took."""
        assert self.proc is not None
        t0 = time.monotonic()
        self.proc.send_signal(sig)
        self.proc.wait(timeout=30)
        took = time.monotonic() - t0
        if sig == signal.SIGKILL:  # its process group: the fork server and the job processes go with it
            try:
                os.killpg(self.proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        self.client.close()
        self._log.close()
        return took

    def stop(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.signal(signal.SIGTERM)

    def submit(self, kind: str, options: dict, problem: int | str = DEFAULT_TEXT) -> dict:
        r = self.client.post("/api/jobs", json={"kind": kind, "problem": problem, "options": options})
        assert r.status_code in (200, 201), r.text
        return r.json()

    def wait(self, jid: int, timeout_s: float = 120.0, states: tuple[str, ...] = FINAL) -> dict:
        t0 = time.monotonic()
        while time.monotonic() - t0 < timeout_s:
            job = self.client.get(f"/api/jobs/{jid}").json()
            if job["state"] in states:
                return job
            time.sleep(0.1)
        raise AssertionError(f"job {jid} is still {job['state']} after {timeout_s} s")


def cli_json(*args: str) -> dict:
    """The CLI's ``--json`` object for the same input, to compare a job's result with."""
    import json

    out = subprocess.run([sys.executable, "-m", "sea_tune.cli", *args, "--json"], capture_output=True, text=True,
                         timeout=300)
    return json.loads(out.stdout)
