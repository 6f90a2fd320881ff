"""Run the service: the store, the workers and the HTTP server, until Ctrl-C or SIGTERM, then a clean stop.

On start, jobs a crash left ``running`` go back to the queue; on a stop, the
jobs that were running are terminated and re-queued, so none is lost.
"""

from __future__ import annotations

import contextlib
import signal
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

#: seconds uvicorn waits for open connections (an event stream, say) after a stop before closing them
GRACE_S = 0.5


def serve(host: str = "127.0.0.1", port: int = 8000, db: str | Path = "sea_tune.sqlite", workers: int = 2,
          scheduler: str | None = None, token: str | None = None, job_timeout_s: float | None = None) -> int:
    """Serve until SIGINT or SIGTERM; returns 0 after a clean stop.

    Parameters
    ----------
    host, port : str, int
        Where to listen (the caller refuses a non-loopback host without a token).
    db : str or Path
        The SQLite store (created if missing).
    workers : int
        Jobs run at once, each in its own process.
    scheduler : str, optional
        A Dask scheduler: fronts and robustness studies run their points there.
    token : str, optional
        The bearer token every request must carry.
    job_timeout_s : float, optional
        A job still running after this long fails, s (default :data:`.worker.JOB_TIMEOUT_S`).
    """
    import uvicorn

    from .app import create_app
    from .storage import Store
    from .worker import JOB_TIMEOUT_S, Pool

    store = Store(db)
    back = store.recover()
    pool = Pool(store, workers, scheduler, JOB_TIMEOUT_S if job_timeout_s is None else job_timeout_s)
    app = create_app(store, pool, token)
    config = uvicorn.Config(app, host=host, port=port, log_level="warning", timeout_graceful_shutdown=GRACE_S,
                            lifespan="off", access_log=False)
    server = _server_class()(config)
    print(f"sea-tune serve: http://{host}:{port}/ ({workers if scheduler is None else 'Dask'} workers, "
          f"store {db}{f', {back} job(s) re-queued' if back else ''})", file=sys.stderr, flush=True)
    pool.start()
    try:
        server.run()
    finally:
        app.state.stopping = True
        ids = pool.stop()
        by = f" by {signal.Signals(server.signals[0]).name}" if server.signals else ""
        print(f"sea-tune serve: stopped{by}; {len(ids)} running job(s) re-queued", file=sys.stderr, flush=True)
    return 0


def _server_class() -> type:
    import uvicorn

    class Server(uvicorn.Server):
        """uvicorn's server, whose Ctrl-C and SIGTERM end :func:`serve` with its clean stop rather than being raised
        again (as uvicorn does) into the command line's handlers once the server has stopped."""

        signals: list[int]

        @contextlib.contextmanager
        def capture_signals(self) -> Iterator[None]:
            self.signals = []
            old = {s: signal.signal(s, self._exit) for s in (signal.SIGINT, signal.SIGTERM)}
            try:
                yield
            finally:
                for s, h in old.items():
                    signal.signal(s, h)

        def _exit(self, sig: int, frame: Any) -> None:
            self.signals.append(sig)
            self.should_exit = True
            self.force_exit = len(self.signals) > 1  # a second signal: do not wait for open connections

    return Server
