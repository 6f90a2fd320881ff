"""The service's store: problems, jobs, their states, results and progress, in one SQLite file (WAL mode).

A job is ``queued``, ``running``, ``done``, ``failed`` or ``cancelled``. Every
change is one short transaction, so a crash at any moment leaves each job in
one of those states; :meth:`Store.recover` puts the ones a crash left
``running`` back in the queue. Many readers (the API's threads) share the
file with the one writer at a time that SQLite allows; each thread has its
own connection.
"""

from __future__ import annotations

import hashlib
import json
import sqlite3
import threading
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

STATES = ("queued", "running", "done", "failed", "cancelled")
#: the states a job ends in
FINAL = ("done", "failed", "cancelled")

_SCHEMA = """
CREATE TABLE IF NOT EXISTS problems (
    id INTEGER PRIMARY KEY, name TEXT NOT NULL, text TEXT NOT NULL, sha256 TEXT NOT NULL UNIQUE,
    created_at REAL NOT NULL);
CREATE TABLE IF NOT EXISTS jobs (
    id INTEGER PRIMARY KEY, kind TEXT NOT NULL, problem_id INTEGER NOT NULL REFERENCES problems(id),
    options TEXT NOT NULL, key TEXT NOT NULL, version TEXT NOT NULL,
    state TEXT NOT NULL CHECK (state IN ('queued', 'running', 'done', 'failed', 'cancelled')),
    progress REAL NOT NULL DEFAULT 0, message TEXT, result TEXT, runs INTEGER NOT NULL DEFAULT 0,
    created_at REAL NOT NULL, started_at REAL, finished_at REAL);
CREATE INDEX IF NOT EXISTS jobs_state ON jobs(state, id);
CREATE INDEX IF NOT EXISTS jobs_key ON jobs(key);
CREATE TABLE IF NOT EXISTS extras (
    job_id INTEGER NOT NULL REFERENCES jobs(id), name TEXT NOT NULL, body BLOB NOT NULL, PRIMARY KEY (job_id, name));
"""
_JOB_COLUMNS = "id, kind, problem_id, options, key, version, state, progress, message, runs, created_at, started_at, finished_at"


def job_key(problem_text: str, kind: str, options: Mapping[str, Any], version: str) -> str:
    """The identity of a job's work: same problem text, kind, options and package version, same result."""
    doc = json.dumps([problem_text, kind, dict(options), version], sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(doc.encode("utf-8")).hexdigest()


class Store:
    """The SQLite store at ``path`` (created if missing).

    Parameters
    ----------
    path : str or Path
        The database file.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = str(path)
        self._local = threading.local()
        self._write = threading.Lock()  # one writer of this process at a time: no busy waits between our threads
        with self._write:
            self._db().executescript(_SCHEMA)  # its own transaction

    def _db(self) -> sqlite3.Connection:
        db = getattr(self._local, "db", None)
        if db is None:
            db = sqlite3.connect(self.path, timeout=30.0, isolation_level=None, check_same_thread=False)
            db.row_factory = sqlite3.Row
            db.execute("PRAGMA journal_mode=WAL")
            db.execute("PRAGMA synchronous=NORMAL")  # WAL: a power cut may lose the last commits, never corrupt
            db.execute("PRAGMA foreign_keys=ON")
            self._local.db = db
        return db

    class _Tx:
        def __init__(self, store: Store) -> None:
            self.store = store

        def __enter__(self) -> sqlite3.Connection:
            self.store._write.acquire()
            try:
                self.db = self.store._db()
                self.db.execute("BEGIN IMMEDIATE")  # may raise: another process held the write lock past the timeout
            except BaseException:
                self.store._write.release()  # else every later write of this process would wait for ever
                raise
            return self.db

        def __exit__(self, t: Any, e: Any, tb: Any) -> None:
            try:
                self.db.execute("COMMIT" if t is None else "ROLLBACK")
            finally:
                self.store._write.release()

    def _tx(self) -> Store._Tx:
        return Store._Tx(self)

    # ------------------------------------------------------------ problems
    def add_problem(self, name: str, text: str) -> tuple[dict[str, Any], bool]:
        """``(problem, new)``: store a problem's text (the same text twice is one problem)."""
        sha = hashlib.sha256(text.encode("utf-8")).hexdigest()
        with self._tx() as db:
            row = db.execute("SELECT * FROM problems WHERE sha256 = ?", (sha,)).fetchone()
            if row is not None:
                return dict(row), False
            db.execute("INSERT INTO problems (name, text, sha256, created_at) VALUES (?, ?, ?, ?)",
                       (name, text, sha, time.time()))
            return dict(db.execute("SELECT * FROM problems WHERE sha256 = ?", (sha,)).fetchone()), True

    def problem(self, pid: int) -> dict[str, Any] | None:
        row = self._db().execute("SELECT * FROM problems WHERE id = ?", (pid,)).fetchone()
        return None if row is None else dict(row)

    def problems(self, limit: int = 1000) -> list[dict[str, Any]]:
        rows = self._db().execute("SELECT id, name, sha256, created_at FROM problems ORDER BY id LIMIT ?", (limit,))
        return [dict(r) for r in rows]

    # ------------------------------------------------------------ jobs
    def submit(self, kind: str, problem_id: int, options: Mapping[str, Any], key: str, version: str
               ) -> tuple[dict[str, Any], bool]:
        """``(job, deduplicated)``: a new queued job, or the earlier job of the same key that is done or under way."""
        with self._tx() as db:
            row = db.execute(f"SELECT {_JOB_COLUMNS} FROM jobs WHERE key = ? AND state IN ('queued', 'running', 'done') "
                             "ORDER BY state = 'done' DESC, id LIMIT 1", (key,)).fetchone()
            if row is not None:
                return _job(row), True
            cur = db.execute("INSERT INTO jobs (kind, problem_id, options, key, version, state, created_at) "
                             "VALUES (?, ?, ?, ?, ?, 'queued', ?)",
                             (kind, problem_id, json.dumps(dict(options), sort_keys=True), key, version, time.time()))
            return _job(db.execute(f"SELECT {_JOB_COLUMNS} FROM jobs WHERE id = ?", (cur.lastrowid,)).fetchone()), False

    def job(self, jid: int) -> dict[str, Any] | None:
        row = self._db().execute(f"SELECT {_JOB_COLUMNS} FROM jobs WHERE id = ?", (jid,)).fetchone()
        return None if row is None else _job(row)

    def jobs(self, state: str | None = None, kind: str | None = None, problem_id: int | None = None,
             limit: int = 1000) -> list[dict[str, Any]]:
        """The jobs, newest last, filtered by state, kind and problem."""
        where, args = [], []
        for col, val in (("state", state), ("kind", kind), ("problem_id", problem_id)):
            if val is not None:
                where.append(f"{col} = ?")
                args.append(val)
        sql = f"SELECT {_JOB_COLUMNS} FROM jobs" + (" WHERE " + " AND ".join(where) if where else "")
        rows = self._db().execute(sql + " ORDER BY id LIMIT ?", (*args, limit))
        return [_job(r) for r in rows]

    def result(self, jid: int) -> str | None:
        row = self._db().execute("SELECT result FROM jobs WHERE id = ?", (jid,)).fetchone()
        return None if row is None else row["result"]

    def claim(self) -> dict[str, Any] | None:
        """The oldest queued job, now ``running`` (None if the queue is empty), with its problem's text."""
        with self._tx() as db:
            row = db.execute("UPDATE jobs SET state = 'running', started_at = ?, progress = 0, runs = runs + 1 "
                             "WHERE id = (SELECT id FROM jobs WHERE state = 'queued' ORDER BY id LIMIT 1) "
                             f"RETURNING {_JOB_COLUMNS}", (time.time(),)).fetchone()
            if row is None:
                return None
            job = _job(row)
            job["problem_text"] = db.execute("SELECT text FROM problems WHERE id = ?", (job["problem_id"],)).fetchone()[0]
            return job

    def progress(self, jid: int, fraction: float) -> None:
        with self._tx() as db:
            db.execute("UPDATE jobs SET progress = ? WHERE id = ? AND state = 'running'", (fraction, jid))

    def finish(self, jid: int, state: str, result: str | None = None, message: str | None = None) -> bool:
        """End a running job as ``done`` or ``failed``; False if it was no longer running (cancelled meanwhile)."""
        with self._tx() as db:
            cur = db.execute("UPDATE jobs SET state = ?, result = ?, message = ?, finished_at = ?, "
                             "progress = CASE WHEN ? = 'done' THEN 1 ELSE progress END WHERE id = ? AND state = 'running'",
                             (state, result, message, time.time(), state, jid))
            return cur.rowcount == 1

    def cancel(self, jid: int) -> str | None:
        """Cancel a queued or running job; returns its state before (None: no such job)."""
        with self._tx() as db:
            row = db.execute("SELECT state FROM jobs WHERE id = ?", (jid,)).fetchone()
            if row is None:
                return None
            if row["state"] in ("queued", "running"):
                db.execute("UPDATE jobs SET state = 'cancelled', finished_at = ?, message = 'cancelled' WHERE id = ?",
                           (time.time(), jid))
            return str(row["state"])

    def requeue(self, jids: list[int] | None = None) -> int:
        """Put running jobs (these, or all of them) back in the queue; returns how many."""
        with self._tx() as db:
            if jids is None:
                cur = db.execute("UPDATE jobs SET state = 'queued', started_at = NULL, progress = 0 WHERE state = 'running'")
            else:
                cur = db.executemany("UPDATE jobs SET state = 'queued', started_at = NULL, progress = 0 "
                                     "WHERE id = ? AND state = 'running'", [(j,) for j in jids])
            return cur.rowcount

    def recover(self) -> int:
        """On start: the jobs a crash left ``running`` go back to ``queued``."""
        return self.requeue()

    # ------------------------------------------------------------ derived files (report, header)
    def extra(self, jid: int, name: str) -> bytes | None:
        row = self._db().execute("SELECT body FROM extras WHERE job_id = ? AND name = ?", (jid, name)).fetchone()
        return None if row is None else bytes(row[0])

    def put_extra(self, jid: int, name: str, body: bytes) -> None:
        with self._tx() as db:
            db.execute("INSERT OR REPLACE INTO extras (job_id, name, body) VALUES (?, ?, ?)", (jid, name, body))


def _job(row: sqlite3.Row) -> dict[str, Any]:
    d = dict(row)
    d["options"] = json.loads(d["options"])
    return d
