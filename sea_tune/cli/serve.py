"""``sea-tune serve``: the tuning service (HTTP API, job queue, web page); needs ``sea_tune[serve]``."""

from __future__ import annotations

import argparse

NAME = "serve"
HELP = "the tuning service: an HTTP API with a persistent job queue and a web page (needs sea_tune[serve])"
_LOOPBACK = ("127.0.0.1", "::1", "localhost")


def add_arguments(a: argparse.ArgumentParser) -> None:
    """The subcommand's options."""
    a.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1; any other needs --token-file)")
    a.add_argument("--port", type=int, default=8000, help="port (default 8000)")
    a.add_argument("--db", metavar="FILE", default="sea_tune.sqlite", help="the SQLite job store (default sea_tune.sqlite)")
    g = a.add_mutually_exclusive_group()
    g.add_argument("--workers", metavar="N", type=int, help="jobs run at once, each in its own process (default 2)")
    g.add_argument("--scheduler", metavar="ADDRESS",
                   help="run the points of fronts and robustness studies on the Dask cluster at ADDRESS")
    a.add_argument("--token-file", metavar="FILE", help="every request must carry 'Authorization: Bearer' this file's token")
    a.add_argument("--job-timeout", metavar="S", type=float, default=3600.0,
                   help="a job still running after S seconds is stopped and fails (default 3600)")


def run(args: argparse.Namespace) -> int:
    """Check the options, then serve until Ctrl-C or SIGTERM; exit code 0."""
    from importlib.util import find_spec

    from .._validate import count, max_workers
    from ..errors import SeaTuneError

    if args.host not in _LOOPBACK and args.token_file is None:
        raise SeaTuneError(f"--host {args.host} is not loopback: give --token-file FILE too, so that every request "
                           "needs the bearer token")
    if not 0 < args.port < 65536:
        raise SeaTuneError(f"--port must be a port number in 1-65535, got {args.port}")
    workers = count("--workers", args.workers if args.workers is not None else 2, "workers", high=max_workers())
    if not (args.job_timeout > 0 and args.job_timeout < float("inf")):
        raise SeaTuneError(f"--job-timeout must be a positive number of seconds, got {args.job_timeout:g}")
    token = _token(args.token_file) if args.token_file is not None else None
    missing = [m for m in ("fastapi", "uvicorn") if find_spec(m) is None]
    if missing:
        raise SeaTuneError(f"sea-tune serve needs {' and '.join(missing)}: pip install 'sea_tune[serve]'")
    from ..service.server import serve
    from ._signals import exit_now

    code = serve(args.host, args.port, args.db, workers, args.scheduler, token, args.job_timeout)
    exit_now(code)  # every job is back in the store, committed: the interpreter's slow teardown adds nothing
    return code


def _token(path: str) -> str:
    from .._io import read_user_text
    from ..errors import SeaTuneError

    token = read_user_text(path, "token file", max_bytes=4096).strip()
    if len(token) < 16 or any(c.isspace() for c in token):
        raise SeaTuneError(f"token file {path} must hold one token of at least 16 characters and no spaces")
    return token
