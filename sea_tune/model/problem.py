"""Problem definitions: plant, sensors, targets, add-on settings and reference gains.

A problem is read from a TOML file (see ``problems/symbitron.toml``) or built
in Python. The built-in default is the paper's Symbitron SEA (Table 2), shipped
inside the package so that it works from any directory after ``pip install``.
"""

from __future__ import annotations

import re
import sys
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import Any

from .. import _validate as v
from .._io import check_depth, read_user_bytes, too_deep_message
from ..errors import ParameterError, ProblemFileError, SeaTuneError
from ..units import TWO_PI
from .gains import CPIDGains
from .implementation import Implementation
from .plant import Plant, Sensors

DEFAULT_PROBLEM = "symbitron.toml"


@dataclass(frozen=True)
class Target:
    """Closed-loop targets of the analytic tuning rules.

    Parameters
    ----------
    bandwidth_hz : float
        Target -3 dB torque bandwidth, Hz.
    damping_ratio : float
        Target damping ratio of FSFt, FSFm and MRAC.
    damping_ratio_pd : float
        Target damping ratio of PD and its variants.
    """

    bandwidth_hz: float
    damping_ratio: float = 0.7
    damping_ratio_pd: float = 1.0

    def __post_init__(self) -> None:
        for name, limit in (("bandwidth_hz", "frequency"), ("damping_ratio", "damping_ratio"), ("damping_ratio_pd", "damping_ratio")):
            object.__setattr__(self, name, v.positive(f"target.{name}", getattr(self, name), limit=limit))


@dataclass(frozen=True)
class AddonSpec:
    """Settings of a DOB or AF add-on.

    Parameters
    ----------
    filter_hz : float
        Cut-off of the Butterworth filter Q, Hz.
    alpha : float or None
        Add-on gain in [0, 1]; None selects the exact marginally passive value.
    """

    filter_hz: float
    alpha: float | None = None
    kind: str = "dob"

    def __post_init__(self) -> None:
        object.__setattr__(self, "filter_hz", v.positive(f"{self.kind}.filter_hz", self.filter_hz, limit="frequency"))
        if self.alpha is not None:
            a = v.nonnegative(f"{self.kind}.alpha", self.alpha, "alpha lies in [0, 1]")
            if a > 1:
                raise ParameterError(f"{self.kind}.alpha must be at most 1, got {a!r}; alpha lies in [0, 1]")
            object.__setattr__(self, "alpha", a)


@dataclass(frozen=True)
class AnalysisSettings:
    """Frequency bands of the scalar metrics.

    Parameters
    ----------
    impedance_band_hz : (float, float)
        Band of the mean apparent impedance, Hz (log-spaced mean of dB).
    noise_band_hz : (float, float)
        Band over which white sensor noise is spread for the RMS noise torque,
        Hz; its upper end is the Nyquist frequency of the sensor sampling.
    """

    impedance_band_hz: tuple[float, float] = (0.1, 10.0)
    noise_band_hz: tuple[float, float] = (0.0, 500.0)

    def __post_init__(self) -> None:
        object.__setattr__(self, "impedance_band_hz", v.band("analysis.impedance_band_hz", self.impedance_band_hz))
        object.__setattr__(self, "noise_band_hz", v.band("analysis.noise_band_hz", self.noise_band_hz, allow_zero_low=True))


@dataclass(frozen=True)
class Problem:
    """A complete sea_tune problem.

    Parameters
    ----------
    plant : Plant
    sensors : Sensors
    target : Target
    dob, af : AddonSpec
        Add-on settings.
    cpid : CPIDGains or None
        Reference cascaded-PID gains; None if the problem gives none.
    analysis : AnalysisSettings
    name : str
    extra : dict
        Further tables (for example ``[tune]``) kept verbatim for the tools
        that read them.
    implementation : Implementation or None
        How the controller runs (``[implementation]``): sample rate, delay,
        derivative filter, integrator leak. None is the ideal continuous
        model of the paper's Section 3.
    controller_plant : Plant or None
        The plant model the controller's law is built with (the DOB's nominal
        inverse, AF's inertia), when it is not ``plant``: a problem whose
        plant carries a model error (:meth:`with_plant_errors`). None: the
        controller knows the plant exactly.

    Raises
    ------
    ParameterError
        The target bandwidth is more than 1e4 times above or below the
        plant's natural frequency ``sqrt(k/j_m)/(2 pi)`` (the
        ``bandwidth_ratio`` limit of :data:`sea_tune._validate.LIMITS`).
    """

    plant: Plant
    sensors: Sensors
    target: Target
    dob: AddonSpec = field(default_factory=lambda: AddonSpec(10.0, kind="dob"))
    af: AddonSpec = field(default_factory=lambda: AddonSpec(20.0, kind="af"))
    cpid: CPIDGains | None = None
    analysis: AnalysisSettings = field(default_factory=AnalysisSettings)
    name: str = "problem"
    extra: Mapping[str, Any] = field(default_factory=dict)
    implementation: Implementation | None = None
    controller_plant: Plant | None = None

    def __post_init__(self) -> None:
        # each value may be in range and the pair still absurd: a loop 1e9 times slower than its
        # spring's resonance cancels to zero in the analytic rules' float arithmetic
        fn = self.plant.omega_n / TWO_PI
        bw = self.target.bandwidth_hz
        v.within(f"target.bandwidth_hz / f_n ({bw:g} Hz / {fn:.4g} Hz, f_n = sqrt(k/j_m)/(2 pi))", bw / fn, "bandwidth_ratio")

    def with_bandwidth(self, bandwidth_hz: float) -> Problem:
        """A copy with another target bandwidth, Hz."""
        return replace(self, target=replace(self.target, bandwidth_hz=bandwidth_hz))

    @property
    def law_plant(self) -> Plant:
        """The plant the controller's law is built with: its own model, which a model error leaves nominal."""
        return self.plant if self.controller_plant is None else self.controller_plant

    def with_plant_errors(self, errors: Mapping[str, float]) -> Problem:
        """The true plant off by relative ``errors`` (``{"stiffness": 0.1}`` is +10 %), the controller's model not.

        The controller keeps the law it was designed with (:attr:`law_plant`):
        a model error changes the plant it runs on, not its model-based blocks.
        """
        pl = self.plant
        true = replace(pl, **{k: getattr(pl, k) * (1.0 + e) for k, e in errors.items()})
        return replace(self, plant=true, controller_plant=self.law_plant)

    def ideal(self) -> Problem:
        """The same problem on the ideal continuous model (no ``[implementation]``): ``--ideal``."""
        return replace(self, implementation=None)

    @property
    def model(self) -> str:
        """``"implementation"`` or ``"ideal"``: which model every result of this problem is about."""
        return "ideal" if self.implementation is None else "implementation"


# --------------------------------------------------------------------- reading

_SCHEMA: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    # table: (required keys, optional keys)
    "plant": (("inertia", "damping", "stiffness"), ()),
    "sensors": (("torque", "motor_velocity", "output_acceleration"), ()),
    "target": (("bandwidth_hz",), ("damping_ratio", "damping_ratio_pd")),
    "dob": (("filter_hz",), ("alpha",)),
    "af": (("filter_hz",), ("alpha",)),
    "cpid": (("KPo", "KIo", "KDo", "KPi", "KIi"), ()),
    "analysis": ((), ("impedance_band_hz", "noise_band_hz")),
    "implementation": ((), ("sample_hz", "delay_samples", "torque_derivative_filter_hz", "integrator_leak", "passivity_band_hz")),
}
_REQUIRED_TABLES = ("plant", "sensors", "target")
#: tables owned by other modules, validated there
_PASSTHROUGH_TABLES = ("tune", "bench")  # [bench]: sea_tune.bench.plant.BenchSettings
_TOP_LEVEL = ("name", "description")


def _table(doc: Mapping[str, Any], name: str, where: str) -> dict[str, Any]:
    tab = doc[name]
    if not isinstance(tab, dict):
        raise ProblemFileError(f"{where}: [{name}] must be a table, got {type(tab).__name__}")
    req, opt = _SCHEMA[name]
    unknown = sorted(set(tab) - set(req) - set(opt))
    if unknown:
        raise ProblemFileError(
            f"{where}: unknown key(s) {', '.join(f'{name}.{k}' for k in unknown)}; "
            f"[{name}] takes {', '.join(req + opt)}"
        )
    missing = [k for k in req if k not in tab]
    if missing:
        raise ProblemFileError(
            f"{where}: missing key(s) {', '.join(f'{name}.{k}' for k in missing)}; add them to [{name}]"
        )
    return tab


def problem_from_dict(doc: Mapping[str, Any], where: str = "problem") -> Problem:
    """Build and validate a :class:`Problem` from a parsed TOML document.

    Raises
    ------
    ProblemFileError
        Unknown, missing or ill-typed keys and tables.
    ParameterError
        Values that are not finite or out of range; the message names the key.
    """
    known = set(_SCHEMA) | set(_PASSTHROUGH_TABLES) | set(_TOP_LEVEL)
    unknown = sorted(set(doc) - known)
    if unknown:
        raise ProblemFileError(
            f"{where}: unknown table(s) or key(s) {', '.join(unknown)}; "
            f"valid tables are {', '.join(sorted(set(_SCHEMA) | set(_PASSTHROUGH_TABLES)))}"
        )
    missing = [t for t in _REQUIRED_TABLES if t not in doc]
    if missing:
        raise ProblemFileError(f"{where}: missing table(s) {', '.join(f'[{t}]' for t in missing)}")
    name = doc.get("name", Path(where).stem)
    for key in _TOP_LEVEL:
        if not isinstance(doc.get(key, ""), str):
            raise ProblemFileError(f'{where}: {key} must be a string (in quotes), got {type(doc[key]).__name__} {doc[key]!r}')
    extra = {t: doc[t] for t in _PASSTHROUGH_TABLES if t in doc}
    for t, tab in extra.items():
        if not isinstance(tab, dict):
            raise ProblemFileError(f"{where}: [{t}] must be a table, got {type(tab).__name__}")
    try:
        plant = Plant(**_table(doc, "plant", where))
        sensors = Sensors(**_table(doc, "sensors", where))
        target = Target(**_table(doc, "target", where))
        dob = AddonSpec(**_table(doc, "dob", where), kind="dob") if "dob" in doc else AddonSpec(10.0, kind="dob")
        af = AddonSpec(**_table(doc, "af", where), kind="af") if "af" in doc else AddonSpec(20.0, kind="af")
        cpid = _cpid(_table(doc, "cpid", where)) if "cpid" in doc else None
        analysis = AnalysisSettings(**_table(doc, "analysis", where)) if "analysis" in doc else AnalysisSettings()
        impl = Implementation(**_table(doc, "implementation", where)) if "implementation" in doc else None
        if impl is not None and "noise_band_hz" not in doc.get("analysis", {}):
            # sampled white noise is flat up to the Nyquist frequency (an explicit band is kept)
            analysis = replace(analysis, noise_band_hz=(0.0, impl.nyquist_hz))
        return Problem(plant, sensors, target, dob, af, cpid, analysis, name, extra, impl)
    except ProblemFileError:
        raise
    except SeaTuneError as exc:
        raise type(exc)(f"{where}: {exc}") from None


def _cpid(tab: Mapping[str, Any]) -> CPIDGains:
    try:
        gains = CPIDGains(**tab)
    except ParameterError as exc:
        raise ParameterError(str(exc).replace("gains.", "cpid.")) from None
    for k, x in gains.as_dict().items():  # a file's gains: also within the documented range
        v.nonnegative(f"cpid.{k}", x, limit="gain")
    return gains


def load_problem(path: str | Path | None = None) -> Problem:
    """Read a problem file; ``None`` gives the built-in default (Symbitron SEA).

    Parameters
    ----------
    path : str or Path, optional
        TOML problem file.
    """
    if path is None:
        text = resources.files("sea_tune.problems").joinpath(DEFAULT_PROBLEM).read_text("utf-8")
        where = f"built-in {DEFAULT_PROBLEM}"
    else:
        where = str(path)
        text = _read_problem_text(path)
    return problem_from_text(text, where)


def problem_from_text(text: str, where: str = "problem") -> Problem:
    """A problem from the text of a TOML problem file (as :func:`load_problem` reads one), with the same messages.

    Parameters
    ----------
    text : str
        The file's text (an uploaded problem, say).
    where : str
        What the messages call it, as they would call the file by its path.
    """
    return problem_from_dict(_parse_toml(text.removeprefix("\ufeff"), where), where)


def _read_problem_text(path: str | Path) -> str:
    """A problem file's text, at most ``LIMITS["input_bytes"]`` long; a UTF-8 byte-order mark is dropped."""
    data = read_user_bytes(path, "problem file", ProblemFileError, int(v.LIMITS["input_bytes"].high))
    try:
        return data.decode("utf-8-sig")  # a UTF-8 byte-order mark, as some editors write, is dropped
    except UnicodeDecodeError as exc:
        raise ProblemFileError(
            f"problem file {path} is not UTF-8 text (byte 0x{exc.object[exc.start]:02x} at offset {exc.start}); "
            "save it as UTF-8"
        ) from None


def _parse_toml(text: str, where: str) -> dict[str, Any]:
    """The TOML document, nested at most ``LIMITS["nesting_depth"]`` deep; any failure is one ProblemFileError."""
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ProblemFileError(f"{where} is not valid TOML: {exc}{_quote_line(text, str(exc))}") from None
    except RecursionError:  # arrays or inline tables nested about a thousand deep
        raise ProblemFileError(too_deep_message(where)) from None
    except ValueError:  # an integer of more than 4300 digits, which Python will not convert
        raise ProblemFileError(
            f"{where}: an integer has more than {sys.get_int_max_str_digits()} digits; no quantity needs one "
            "(write a float such as 1e300 if you mean a huge number)"
        ) from None
    return check_depth(doc, where, ProblemFileError)


def _quote_line(text: str, message: str) -> str:
    """``: `inertia = 2.0``` for a TOML error "(at line N, ...)", so that the message shows the key."""
    m = re.search(r"at line (\d+)", message)
    lines = text.splitlines()
    if m is None or not 1 <= int(m.group(1)) <= len(lines):
        return ""
    line = re.sub(r"\s+#.*$", "", lines[int(m.group(1)) - 1]).strip()  # the key and value, not the comment
    return f": `{line[:80]}`" if line else ""


def default_problem() -> Problem:
    """The paper's Symbitron SEA, Table 2, with a 30 Hz target."""
    return load_problem(None)

