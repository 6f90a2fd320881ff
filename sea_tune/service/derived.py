"""What the service derives from a done job, in a process of its own: its report, its C header, its figures' data.

Each is computed once, on first request, from the stored result (and the
problem), by the library and the report module, then kept in the store.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import Any

#: what can be derived, and the media type of each
MEDIA = {"report": "text/html; charset=utf-8", "header": "text/x-c; charset=utf-8", "figures": "application/json"}
#: seconds a derivation may take before it is a 504
TIMEOUT_S = 300.0


def derive(what: str, job: Mapping[str, Any], problem_text: str, result_text: str) -> bytes:
    """``report``, ``header`` or ``figures`` of a done job.

    Raises
    ------
    SeaTuneError
        The job's kind has no such thing (a 409).
    """
    return {"report": _report, "header": _header, "figures": _figures}[what](job, problem_text, result_text)


def _report(job: Mapping[str, Any], text: str, result: str) -> bytes:
    from ..errors import SeaTuneError
    from ..report.assemble import build_report
    from .jobs import problem_of, result_object

    obj = result_object(job["kind"], text, job["options"], result)
    if obj is None:
        raise SeaTuneError(f"a {job['kind']} job has no report (analyze, solve, pareto, robust and simulate jobs have)")
    rep = build_report(obj, problem_of(text, job["options"], job["kind"]), command=f"sea-tune serve: job {job['id']}")
    return rep.html().encode("utf-8")


def _header(job: Mapping[str, Any], text: str, result: str) -> bytes:
    """An export job's C header, or the header of a solve job's tuned gains on the job's problem."""
    from ..errors import SeaTuneError
    from .jobs import export_text

    doc = json.loads(result)
    if job["kind"] == "export" and "header" in doc:
        return doc["header"].encode("utf-8")
    if job["kind"] != "solve" or not isinstance(doc.get("gains"), dict):
        raise SeaTuneError(f"job {job['id']} has no C header: it is the header of a solve job with gains, "
                           "or of an export job with format c")
    c, refusals = export_text(text, {"controller": doc["name"], "gains": doc, "format": "c", "force": True,
                                     "prefix": "sea"})
    return c.encode("utf-8")


def _figures(job: Mapping[str, Any], text: str, result: str) -> bytes:
    """Each design's H and Z on the report's grid (the report's own subjects): the page's interactive plots."""
    import numpy as np

    from ..report.assemble import report_data
    from .jobs import problem_of, result_object

    if job["kind"] not in ("analyze", "solve"):
        return json.dumps({"subjects": []}).encode("utf-8")
    obj = result_object(job["kind"], text, job["options"], result)
    if obj is None:
        return json.dumps({"subjects": []}).encode("utf-8")
    data = report_data(obj, problem_of(text, job["options"], job["kind"]))

    def curve(x: Any) -> dict[str, list[float]]:
        return {"db": (20 * np.log10(np.abs(x))).tolist(), "deg": np.degrees(np.angle(x)).tolist()}

    subs = [{"label": s.label, "controller": s.controller, "role": s.role,
             "frequency_hz": s.frequency_hz.tolist(), "H": curve(s.response.H), "Z": curve(s.response.Z),
             "certified": bool(s.summary.passive), "bandwidth_hz": s.summary.bandwidth_hz} for s in data.subjects]
    return json.dumps({"subjects": subs, "target_bandwidth_hz": data.target_bandwidth_hz}).encode("utf-8")


def _child(conn: Any, what: str, job: dict[str, Any], text: str, result: str) -> None:
    from ..errors import SeaTuneError

    try:
        conn.send(("ok", derive(what, job, text, result)))
    except SeaTuneError as exc:
        conn.send(("user", " ".join(str(exc).splitlines())))
    except Exception as exc:  # noqa: BLE001 - one line back to the API, never a traceback
        conn.send(("internal", f"{type(exc).__name__}: {' '.join(str(exc).splitlines())}"))


def derive_in_process(ctx: Any, what: str, job: dict[str, Any], text: str, result: str) -> tuple[str, Any]:
    """:func:`derive` in a process of ``ctx``; ``("ok", bytes)``, ``("user", message)`` or ``("internal", message)``."""
    mine, theirs = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_child, args=(theirs, what, job, text, result), daemon=True)
    proc.start()
    theirs.close()
    try:
        if mine.poll(TIMEOUT_S):
            return mine.recv()
        return "internal", f"the {what} took longer than {TIMEOUT_S:g} s"
    except EOFError:
        return "internal", f"the {what}'s process ended with exit code {proc.exitcode}"
    finally:
        mine.close()
        proc.join(1.0)
        if proc.is_alive():
            proc.kill()
