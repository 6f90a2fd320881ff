"""The API's typed requests and responses (pydantic), from which FastAPI writes the OpenAPI schema at ``/docs``.

A job's options are the command's options by their ``--json``-era names
(argparse ``dest``), with the command line's defaults; unknown options are
refused, so a typo is a 422 rather than a silently ignored field.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

Kind = Literal["analyze", "solve", "pareto", "robust", "simulate", "identify", "export"]
State = Literal["queued", "running", "done", "failed", "cancelled"]
Gains = dict[str, Any]


class _Options(BaseModel):
    model_config = ConfigDict(extra="forbid")


class AnalyzeOptions(_Options):
    controller: list[str] | None = Field(None, description="controllers (default: the paper's nine)")
    ideal: bool = Field(False, description="the ideal continuous model")
    response: int | None = Field(None, description="add each controller's H and Z at N frequencies")
    settling_band: float = Field(0.02, description="the step's settling band, a fraction in (0, 1)")


class SolveOptions(_Options):
    controller: str = "cpid"
    bandwidth_hz: float | None = Field(None, description="target bandwidth, Hz")
    method: Literal["auto", "nlp", "convex"] | None = None
    seed: int | None = None
    robustness: float | None = Field(None, description="relative model error the design must survive")
    overshoot_pct: float | None = Field(None, description="bound on the torque step's overshoot, %")
    ideal: bool = False


class ParetoOptions(_Options):
    controller: list[str] = Field(..., min_length=1)
    x: str = "noise_rms"
    y: str = "impedance_db"
    points: int = 20
    method: Literal["epsilon", "weighted"] = "epsilon"
    ideal: bool = False


class RobustOptions(_Options):
    controller: str
    gains: Gains | None = Field(None, description="{name: value}, or a solve result (default: the analytic tuning)")
    error_pct: float = 10.0
    vary: list[Literal["inertia", "damping", "stiffness"]] | None = None
    samples: int = 32
    seed: int = 0
    ideal: bool = False


class SimulateOptions(_Options):
    experiment: Literal["torque-id", "impedance-id", "impact", "step"]
    controller: str
    gains: Gains | None = None
    linear: bool = False
    seed: int | None = None
    settling_band: float = 0.02


class IdentifyOptions(_Options):
    log: str = Field(..., description="the log's CSV text (sea_tune.bench.logs format)")
    kind: Literal["torque", "impedance"]
    torque_limit: float | None = None


class ExportOptions(_Options):
    controller: str
    gains: Gains | None = None
    format: Literal["json", "c"] = "c"
    cmsis: bool = False
    prefix: str | None = None
    force: bool = False


OPTIONS: dict[str, type[_Options]] = {
    "analyze": AnalyzeOptions, "solve": SolveOptions, "pareto": ParetoOptions, "robust": RobustOptions,
    "simulate": SimulateOptions, "identify": IdentifyOptions, "export": ExportOptions,
}


class ProblemIn(BaseModel):
    model_config = ConfigDict(extra="forbid")
    text: str = Field(..., description="the TOML problem file's text")


class ProblemOut(BaseModel):
    id: int
    name: str
    sha256: str
    created_at: float
    new: bool = Field(False, description="false: the same text was uploaded before, and this is that problem")


class ProblemDetail(ProblemOut):
    text: str
    parameters: dict[str, Any] = Field(..., description="the problem file's tables")


class JobIn(BaseModel):
    model_config = ConfigDict(extra="forbid")
    kind: Kind
    problem: int | str = Field(..., description="a problem's id, or a TOML problem's text (uploaded with the job)")
    options: dict[str, Any] = Field(default_factory=dict, description="the command's options; see the *Options schemas")


class JobOut(BaseModel):
    id: int
    kind: Kind
    problem_id: int
    options: dict[str, Any]
    state: State
    progress: float
    message: str | None
    runs: int
    version: str
    created_at: float
    started_at: float | None
    finished_at: float | None
    deduplicated: bool = Field(False, description="true: an identical job was done or under way, and this is it")


class ErrorOut(BaseModel):
    status: Literal["error"] = "error"
    message: str
