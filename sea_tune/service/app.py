"""The service's HTTP API (FastAPI): problems, jobs, their results, reports and headers, live events, the page.

Every error is ``{"status": "error", "message": ...}`` with a 4xx or 5xx
code, never a traceback. The guards (see :mod:`.guards`) come first: the
bearer token when one is set, the 1 MiB body limit, and the refusal of
state-changing requests from another origin.
"""

from __future__ import annotations

import asyncio
import json
import tomllib
from importlib import resources
from typing import Any

from fastapi import FastAPI, HTTPException, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.exceptions import RequestValidationError
from fastapi.responses import HTMLResponse, JSONResponse, PlainTextResponse, Response, StreamingResponse
from pydantic import ValidationError
from starlette.exceptions import HTTPException as StarletteHTTPException

from .derived import MEDIA, derive_in_process
from .guards import Guards, error
from .models import OPTIONS, ErrorOut, JobIn, JobOut, ProblemDetail, ProblemIn, ProblemOut
from .storage import FINAL, Store, job_key

#: seconds between two looks at a job for its event stream
EVENT_POLL_S = 0.2
_ERRORS: dict[int | str, dict[str, Any]] = {c: {"model": ErrorOut} for c in (400, 401, 403, 404, 409, 413, 422, 500)}


def version() -> str:
    """The package version (part of every job's identity)."""
    from importlib.metadata import PackageNotFoundError
    from importlib.metadata import version as v

    try:
        return v("sea_tune")
    except PackageNotFoundError:
        return "unknown"


def _one_line(exc: ValidationError | RequestValidationError) -> str:
    parts = []
    for e in exc.errors():
        where = ".".join(str(x) for x in e.get("loc", ()) if x != "body")
        parts.append(f"{where}: {e.get('msg', 'invalid')}" if where else str(e.get("msg", "invalid")))
    return "; ".join(parts)


def check_problem(text: str) -> Any:
    """The problem of an uploaded text, checked as every command checks a problem file (a 422 otherwise)."""
    from ..bench.checked import read_checked
    from ..errors import SeaTuneError

    try:
        return read_checked(text=text, where="problem")[0]
    except SeaTuneError as exc:
        raise HTTPException(422, " ".join(str(exc).splitlines())) from None


def create_app(store: Store, pool: Any, token: str | None = None, *, max_body: int = 1 << 20) -> FastAPI:
    """The ASGI app over ``store``, running jobs on ``pool`` (:class:`.worker.Pool`)."""
    app = FastAPI(title="sea_tune", version=version(), responses=_ERRORS,
                  description="Certified SEA torque-controller tuning as a service: jobs are the CLI's commands.")
    app.state.stopping = False
    _handlers(app)
    _problem_routes(app, store)
    _job_routes(app, store, pool)
    _derived_routes(app, store, pool)
    _page_routes(app)
    return Guards(app, token=token, max_body=max_body)  # type: ignore[return-value]


def _handlers(app: FastAPI) -> None:
    @app.exception_handler(StarletteHTTPException)
    async def http_error(request: Request, exc: StarletteHTTPException) -> JSONResponse:
        return error(exc.status_code, str(exc.detail))

    @app.exception_handler(RequestValidationError)
    async def invalid(request: Request, exc: RequestValidationError) -> JSONResponse:
        return error(422, _one_line(exc))

    @app.exception_handler(Exception)
    async def internal(request: Request, exc: Exception) -> JSONResponse:
        return error(500, f"internal error: {type(exc).__name__}")


def _problem_routes(app: FastAPI, store: Store) -> None:
    @app.post("/api/problems", response_model=ProblemOut, status_code=201)
    def upload_problem(body: ProblemIn) -> Any:
        prob = check_problem(body.text)
        row, new = store.add_problem(prob.name, body.text)
        return {**row, "new": new}

    @app.get("/api/problems", response_model=list[ProblemOut])
    def list_problems() -> Any:
        return store.problems()

    @app.get("/api/problems/{pid}", response_model=ProblemDetail)
    def read_problem(pid: int) -> Any:
        row = store.problem(pid)
        if row is None:
            raise HTTPException(404, f"no problem {pid}")
        return {**row, "parameters": tomllib.loads(row["text"].removeprefix("\ufeff"))}


def _job_routes(app: FastAPI, store: Store, pool: Any) -> None:
    @app.post("/api/jobs", response_model=JobOut, status_code=201)
    def submit(body: JobIn, response: Response) -> Any:
        try:
            options = OPTIONS[body.kind].model_validate(body.options).model_dump()
        except ValidationError as exc:
            raise HTTPException(422, f"options of a {body.kind} job: {_one_line(exc)}") from None
        _check_controllers(options.get("controller"))
        if isinstance(body.problem, str):
            prob = check_problem(body.problem)
            row, _ = store.add_problem(prob.name, body.problem)
        else:
            row = store.problem(body.problem)
            if row is None:
                raise HTTPException(404, f"no problem {body.problem}; upload it to /api/problems first")
        v = version()
        job, dedup = store.submit(body.kind, row["id"], options, job_key(row["text"], body.kind, options, v), v)
        if dedup:
            response.status_code = 200
        else:
            pool.wake()
        return {**job, "deduplicated": dedup}

    @app.get("/api/jobs", response_model=list[JobOut])
    def list_jobs(state: str | None = None, kind: str | None = None, problem: int | None = None,
                  limit: int = 1000) -> Any:
        return store.jobs(state, kind, problem, max(1, min(limit, 10000)))

    @app.get("/api/jobs/{jid}", response_model=JobOut)
    async def read_job(jid: int) -> Any:
        return _job(store, jid)  # one indexed read, well under a millisecond: no thread hop for the pollers

    @app.delete("/api/jobs/{jid}", response_model=JobOut)
    def cancel(jid: int) -> Any:
        before = store.cancel(jid)
        if before is None:
            raise HTTPException(404, f"no job {jid}")
        if before in FINAL:
            raise HTTPException(409, f"job {jid} is {before}: there is nothing to cancel")
        pool.cancel(jid)
        return _job(store, jid)

    @app.get("/api/jobs/{jid}/events", response_class=StreamingResponse,
             responses={200: {"content": {"text/event-stream": {}}}})
    async def events(jid: int) -> StreamingResponse:
        await run_in_threadpool(_job, store, jid)  # a 404 before the stream starts
        return StreamingResponse(_stream(app, store, jid), media_type="text/event-stream",
                                 headers={"Cache-Control": "no-cache", "X-Accel-Buffering": "no"})

    @app.get("/api/jobs/{jid}/result.json", responses={200: {"content": {"application/json": {}}}})
    def result(jid: int) -> Response:
        job = _job(store, jid)
        if job["state"] != "done":
            raise HTTPException(409, f"job {jid} is {job['state']}: it has no result"
                                + (f" ({job['message']})" if job["message"] else ""))
        return Response(store.result(jid), media_type="application/json")


def _job(store: Store, jid: int) -> dict[str, Any]:
    job = store.job(jid)
    if job is None:
        raise HTTPException(404, f"no job {jid}")
    return job


async def _stream(app: FastAPI, store: Store, jid: int) -> Any:
    """``event: job`` with the job's JSON at every change of state or progress, until it ends (or the server does)."""
    last = None
    quiet = 0.0
    while not app.state.stopping:
        job = await run_in_threadpool(store.job, jid)
        now = (job["state"], job["progress"], job["message"])
        if now != last:
            last, quiet = now, 0.0
            yield f"event: job\ndata: {json.dumps(JobOut(**job).model_dump())}\n\n"
            if job["state"] in FINAL:
                return
        elif quiet >= 15.0:  # a comment keeps proxies from closing an idle stream
            quiet = 0.0
            yield ": waiting\n\n"
        await asyncio.sleep(EVENT_POLL_S)
        quiet += EVENT_POLL_S


def _derived_routes(app: FastAPI, store: Store, pool: Any) -> None:
    def derived(jid: int, what: str) -> Response:
        job = _job(store, jid)
        if job["state"] != "done":
            raise HTTPException(409, f"job {jid} is {job['state']}: it has no {what} until it is done")
        body = store.extra(jid, what)
        if body is None:
            text = store.problem(job["problem_id"])["text"]
            status, value = derive_in_process(pool.context, what, job, text, store.result(jid))
            if status != "ok":
                raise HTTPException(409 if status == "user" else 500, value)
            store.put_extra(jid, what, value)
            body = value
        headers = {"Content-Disposition": f'attachment; filename="job{jid}.h"'} if what == "header" else {}
        return Response(body, media_type=MEDIA[what], headers=headers)

    @app.get("/api/jobs/{jid}/export.h", response_class=PlainTextResponse)
    def header(jid: int) -> Response:
        return derived(jid, "header")

    @app.get("/api/jobs/{jid}/figures.json")
    def figures(jid: int) -> Response:
        return derived(jid, "figures")

    @app.get("/jobs/{jid}/report/", response_class=HTMLResponse)
    def report(jid: int) -> Response:
        return derived(jid, "report")


def _page_routes(app: FastAPI) -> None:
    pages = resources.files("sea_tune.service") / "pages"
    static = {"app.js": "text/javascript; charset=utf-8", "style.css": "text/css; charset=utf-8"}

    @app.get("/", response_class=HTMLResponse, include_in_schema=False)
    def index() -> Response:
        return Response((pages / "index.html").read_bytes(), media_type="text/html; charset=utf-8")

    @app.get("/static/{name}", include_in_schema=False)
    def asset(name: str) -> Response:
        if name == "plotly.min.js":
            return Response(_plotly(), media_type="text/javascript; charset=utf-8",
                            headers={"Cache-Control": "max-age=86400"})
        if name not in static:  # a fixed list: a request's name never becomes a path
            raise HTTPException(404, f"no file {name!r}")
        return Response((pages / name).read_bytes(), media_type=static[name])


def _plotly() -> bytes:
    """plotly.js as the installed ``plotly`` package ships it: no CDN, works offline."""
    try:
        return (resources.files("plotly") / "package_data" / "plotly.min.js").read_bytes()
    except (ModuleNotFoundError, FileNotFoundError):
        raise HTTPException(500, "plotly is not installed: pip install 'sea_tune[serve]'") from None


def _check_controllers(names: Any) -> None:
    """An unknown controller is a 422 at submission, with the CLI's message, not a job that fails later."""
    from ..errors import SeaTuneError
    from ..model.controllers import get_controller

    for name in [names] if isinstance(names, str) else names or []:
        try:
            get_controller(name)
        except SeaTuneError as exc:
            raise HTTPException(422, " ".join(str(exc).splitlines())) from None
