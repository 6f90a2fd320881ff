"""sea_tune: design, tune and compare certified-passive SEA torque controllers.

The public API:

* :func:`load_problem`, :func:`default_problem`, :class:`Problem`
* :data:`CONTROLLERS`, :func:`get_controller` and the gains types
* :func:`closed_loop`, :func:`analyze`, :func:`report`
* :func:`certify`, :func:`certify_controller`, :func:`alpha_max`
* :func:`solve`, :class:`TuneSpec`, :class:`TuneResult` (the optimisation tuner)
"""

from .analysis import AnalysisResult, ClosedLoop, ControllerReport, Rational, analyze, closed_loop, report
from .controllers import (
    CONTROLLERS,
    PAPER_CONTROLLERS,
    AddonGains,
    Controller,
    CPIDGains,
    FSFmGains,
    Gains,
    MRACGains,
    TorqueFeedbackGains,
    get_controller,
)
from .errors import (
    ParameterError,
    ProblemFileError,
    SeaTuneError,
    UnattainableTargetError,
    UnknownControllerError,
)
from .passivity import PassivityCertificate, alpha_max, certify, certify_controller
from .plant import Plant, Sensors
from .problem import AddonSpec, AnalysisSettings, Problem, Target, default_problem, load_problem
from .spec import TuneSpec
from .tuner import STATUSES, TuneResult, solve

__version__ = "0.1.0"

__all__ = [
    "CONTROLLERS",
    "PAPER_CONTROLLERS",
    "STATUSES",
    "AddonGains",
    "AddonSpec",
    "AnalysisResult",
    "AnalysisSettings",
    "CPIDGains",
    "ClosedLoop",
    "Controller",
    "ControllerReport",
    "FSFmGains",
    "Gains",
    "MRACGains",
    "ParameterError",
    "PassivityCertificate",
    "Plant",
    "Problem",
    "ProblemFileError",
    "Rational",
    "SeaTuneError",
    "Sensors",
    "Target",
    "TorqueFeedbackGains",
    "TuneResult",
    "TuneSpec",
    "UnattainableTargetError",
    "UnknownControllerError",
    "alpha_max",
    "analyze",
    "certify",
    "certify_controller",
    "closed_loop",
    "default_problem",
    "get_controller",
    "load_problem",
    "report",
    "solve",
]
