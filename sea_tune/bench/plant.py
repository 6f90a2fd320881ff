"""The bench's nonlinear SEA, its ``[bench]`` settings, and one run of controller and plant.

**The plant.** The paper's SEA, ``j_m q'' = tau_m - b_m q' - k (q - theta)``,
with ``tau_k = k (q - theta)``, plus what the linear model leaves out:

* motor friction: extra viscous ``b_v q'`` and Coulomb friction with a
  Stribeck peak (stiction),
  ``F(v) = (F_c + (F_s - F_c) exp(-(v/v_s)^2)) tanh(v/v_eps)``, regularised
  below ``v_eps`` so that the motor can stick without an event;
* cogging ``A sin(N q)``, periodic in the motor angle;
* motor torque saturation at ``torque_limit``;
* sensor white noise at the problem's sigma (``[sensors]``), with the
  paper's signs (torque and motor velocity measured minus the noise, output
  acceleration plus);
* encoder quantisation: the spring deflection in counts per revolution
  (the torque is ``k`` times the quantised deflection) and the motor velocity
  to the resolution of a count per sample;
* the output side: locked, driven by a prescribed velocity profile, or free
  with a load inertia, a viscous load damping and two rigid end stops, each a
  stiff unilateral contact (spring and damper that push, never pull).

**How it is integrated.** The controller runs at ``sample_hz`` and holds
its torque (zero-order hold); the plant is stepped at the fixed sub-rate
``substeps * sample_hz`` (10 kHz under 1 kHz by default). On each sub-step
the *linear* part (spring, inertias, damping, and the active contact's
spring and damper) is propagated exactly with its matrix exponential, and
the nonlinear forces (friction, cogging) are held at their value from the
start of the sub-step: an exponential-Euler scheme. With the nonlinear
terms off (``--linear``) it is exact at any step size; with them on it is
first order in the sub-step. The contact's state is re-decided every
sub-step. ``substeps`` and ``friction_smoothing`` are validated together
(:meth:`BenchSettings.check_steps`) so that the explicit parts are stable.
``tests/test_bench.py::test_plant_converges_in_step_size`` measures the
order, and ``benchmarks/bench_bench.py`` records the errors against
sub-steps. Why this scheme rather than a general ODE solver:
``docs/design-notes.md``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, fields, replace
from typing import Any

import numpy as np

from .. import _validate as v
from ..errors import ParameterError, ProblemFileError
from ..model.plant import Plant, Sensors
from ..model.problem import Problem
from .program import ControllerProgram

__all__ = ["OUTPUTS", "BenchSettings", "run"]

#: the output sides a run can have
OUTPUTS = ("locked", "prescribed", "free")
#: wall time of one compiled chunk, s (sized from the measured rate after a first one of FIRST_CHUNK samples)
CHUNK_S, FIRST_CHUNK = 0.1, 1000


@dataclass(frozen=True)
class BenchSettings:
    """The ``[bench]`` table of a problem file: the nonlinear effects and the rig.

    Friction and cogging are off by default; saturation, quantisation and
    noise are on. ``--linear`` (:meth:`linear`) turns every nonlinearity off.

    Parameters
    ----------
    substeps : int
        Plant sub-steps per controller sample (plant rate = ``substeps * sample_hz``).
    seed : int
        Seed of the sensor noise.
    noise : bool
        Sensor white noise at the problem's ``[sensors]`` sigma.
    torque_limit : float
        Motor torque saturation, N m (reflected to the joint); ``inf`` for none.
    viscous : float
        Motor viscous friction beyond the plant's ``b_m``, N m s/rad.
    coulomb : float
        Coulomb friction torque ``F_c``, N m.
    stiction : float
        Break-away (Stribeck peak) torque ``F_s``, N m; 0 means equal to ``coulomb``.
    stribeck_velocity : float
        Stribeck velocity ``v_s``, rad/s.
    friction_smoothing : float
        Regularisation velocity ``v_eps`` of the friction's sign, rad/s.
    cogging : float
        Cogging torque amplitude, N m.
    cogging_cycles : float
        Cogging periods per revolution of the (reflected) motor angle.
    deflection_counts : int
        Counts per revolution of the spring-deflection encoder; 0 for no quantisation.
    motor_counts : int
        Counts per revolution of the motor angle referred to the joint (motor
        encoder counts times the reduction); the motor velocity is quantised
        to one count per sample. 0 for no quantisation.
    load_inertia : float
        Output inertia of the free output, kg m^2.
    load_damping : float
        Viscous damping of the free output, N m s/rad.
    end_stops : (float, float)
        Output angles of the two rigid end stops, rad.
    contact_stiffness : float
        Stiffness of an end-stop contact, N m/rad.
    contact_damping : float
        Damping of an end-stop contact, N m s/rad.
    adapt : bool
        MRAC: run the ``c_hat`` adaptation law.
    adapt_b : bool
        MRAC: also adapt ``b_hat`` (the paper switched it off).
    """

    substeps: int = 10
    seed: int = 0
    noise: bool = True
    torque_limit: float = 100.0
    viscous: float = 0.0
    coulomb: float = 0.0
    stiction: float = 0.0
    stribeck_velocity: float = 0.02
    friction_smoothing: float = 1e-3
    cogging: float = 0.0
    cogging_cycles: float = 4200.0
    deflection_counts: int = 2**20
    motor_counts: int = 2**16 * 100
    load_inertia: float = 0.3
    load_damping: float = 1.0
    end_stops: tuple[float, float] = (-1.0, 1.0)
    contact_stiffness: float = 1.0e4
    contact_damping: float = 10.0
    adapt: bool = True
    adapt_b: bool = False

    def __post_init__(self) -> None:
        for name, limit in (("substeps", "bench_substeps"), ("seed", None), ("deflection_counts", "bench_counts"),
                            ("motor_counts", "bench_counts")):
            val, least = getattr(self, name), 1 if name == "substeps" else 0
            if isinstance(val, bool) or not isinstance(val, int) or val < least:
                raise ParameterError(f"bench.{name} must be a whole number >= {least}, got {val!r}")
            _ = v.within(f"bench.{name}", val, limit) if limit else None
        for name in ("noise", "adapt", "adapt_b"):
            if not isinstance(getattr(self, name), bool):
                raise ParameterError(f"bench.{name} must be true or false, got {getattr(self, name)!r}")
        lim = self.torque_limit
        if isinstance(lim, bool) or not isinstance(lim, (int, float)) or math.isnan(lim) or lim <= 0:
            raise ParameterError(f"bench.torque_limit must be a positive number of N m (inf for none), got {lim!r}")
        if not math.isinf(lim):
            v.within("bench.torque_limit", float(lim), "bench_torque")
        object.__setattr__(self, "torque_limit", float(lim))
        for name, limit in (("viscous", "damping"), ("coulomb", "bench_torque"), ("stiction", "bench_torque"),
                            ("cogging", "bench_torque"), ("load_damping", "damping"), ("contact_damping", "damping")):
            object.__setattr__(self, name, v.nonnegative(f"bench.{name}", getattr(self, name), limit=limit))
        for name, limit in (("stribeck_velocity", "bench_velocity"), ("friction_smoothing", "bench_velocity"),
                            ("cogging_cycles", "bench_cycles"), ("load_inertia", "inertia"),
                            ("contact_stiffness", "stiffness")):
            object.__setattr__(self, name, v.positive(f"bench.{name}", getattr(self, name), limit=limit))
        stops = self.end_stops
        if not isinstance(stops, (list, tuple)) or len(stops) != 2:
            raise ParameterError(f"bench.end_stops must be [lower, upper] in rad, got {stops!r}")
        lo = v.real("bench.end_stops[0]", stops[0], limit="bench_angle")
        hi = v.real("bench.end_stops[1]", stops[1], limit="bench_angle")
        if not lo < 0.0 < hi:
            raise ParameterError(f"bench.end_stops must have lower < 0 < upper (the output starts at 0), got {list(stops)!r}")
        object.__setattr__(self, "end_stops", (lo, hi))
        if self.stiction and self.stiction < self.coulomb:
            raise ParameterError(
                f"bench.stiction = {self.stiction:g} must be at least bench.coulomb = {self.coulomb:g} "
                "(the break-away torque is the Stribeck peak), or 0 for no peak"
            )

    @property
    def breakaway(self) -> float:
        """``F_s``, N m."""
        return self.stiction if self.stiction else self.coulomb

    @property
    def nonlinear(self) -> bool:
        """Whether any nonlinearity is on (MRAC's adaptation included)."""
        return bool(self.noise or self.coulomb or self.stiction or self.cogging or math.isfinite(self.torque_limit)
                    or self.deflection_counts or self.motor_counts or self.adapt)

    def linear(self) -> BenchSettings:
        """``--linear``: no friction, cogging, saturation, quantisation, noise or adaptation.

        Friction means all of it, the extra viscous ``bench.viscous`` too
        (it is linear, but the analysis's plant has only ``b_m``), so that the
        linear bench is the loop ``analyze`` describes. It keeps the
        implementation (sampling, delay, filters) and the rig (the output
        side); MRAC's adaptive terms stay at their converged values, as the
        analysis has them.
        """
        return replace(self, noise=False, torque_limit=math.inf, viscous=0.0, coulomb=0.0, stiction=0.0, cogging=0.0,
                       deflection_counts=0, motor_counts=0, adapt=False, adapt_b=False)

    def check_steps(self, plant: Plant, sample_hz: float) -> None:
        """The explicit parts must be stable and resolved at the plant's sub-step.

        Raises
        ------
        ParameterError
            If the friction's regularised slope ``F_s / v_eps`` or the
            end-stop contact is too stiff for ``substeps``.
        """
        h = 1.0 / (sample_hz * self.substeps)
        slope = self.breakaway / self.friction_smoothing
        if h * slope / plant.inertia > 0.5:
            raise ParameterError(
                f"bench.friction_smoothing = {self.friction_smoothing:g} rad/s makes the friction too stiff for "
                f"the {1 / h:g} Hz plant step (h F_s / (v_eps j_m) = {h * slope / plant.inertia:.3g} > 0.5); "
                f"raise bench.friction_smoothing to at least {2 * h * self.breakaway / plant.inertia:.3g} or bench.substeps"
            )
        wc = math.sqrt(self.contact_stiffness / self.load_inertia)
        if wc * h > 0.5:
            raise ParameterError(
                f"bench.contact_stiffness = {self.contact_stiffness:g} N m/rad on load_inertia = {self.load_inertia:g} "
                f"rings at {wc / (2 * math.pi):.4g} Hz, too fast for the {1 / h:g} Hz plant step; "
                f"raise bench.substeps to at least {math.ceil(2 * wc / sample_hz)}"
            )

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["end_stops"] = list(self.end_stops)
        d["torque_limit"] = None if math.isinf(self.torque_limit) else self.torque_limit
        return d

    @classmethod
    def from_table(cls, tab: Mapping[str, Any], where: str = "problem") -> BenchSettings:
        """Validate a ``[bench]`` table (unknown keys are errors that list the valid ones)."""
        if not isinstance(tab, Mapping):
            raise ProblemFileError(f"{where}: [bench] must be a table, got {type(tab).__name__}")
        names = [f.name for f in fields(cls)]
        unknown = sorted(set(tab) - set(names))
        if unknown:
            raise ProblemFileError(
                f"{where}: unknown key(s) {', '.join('bench.' + k for k in unknown)}; [bench] takes {', '.join(names)}"
            )
        d = dict(tab)
        if "end_stops" in d and isinstance(d["end_stops"], list):
            d["end_stops"] = tuple(d["end_stops"])
        try:
            return cls(**d)
        except ParameterError as exc:
            raise ParameterError(f"{where}: {exc}") from None

    @classmethod
    def from_problem(cls, problem: Problem) -> BenchSettings:
        """The problem's ``[bench]`` table, or the defaults."""
        return cls.from_table(problem.extra.get("bench", {}), problem.name)


# ------------------------------------------------------------- matrices


def _expm(m: np.ndarray) -> np.ndarray:
    from scipy.linalg import expm

    return expm(m)


def plant_matrices(plant: Plant, s: BenchSettings, h: float, output: str) -> dict[str, np.ndarray]:
    """Exact sub-step propagators of the linear part, per contact state.

    The state is ``x = [q - theta, q_dot, theta, theta_dot]``. With the
    motor-side force ``f`` (motor torque plus held nonlinear forces) held and
    the prescribed velocity ``v`` linear over the sub-step,
    ``x+ = phi x + gu f + gc + gv0 v0 + gv1 v1``, from one matrix exponential
    of the system augmented with the inputs (Van Loan).
    """
    j, b, k = plant.inertia, plant.damping + s.viscous, plant.stiffness
    jl, bl, kc, dc = s.load_inertia, s.load_damping, s.contact_stiffness, s.contact_damping
    lo, hi = s.end_stops
    # augmented state [x(4), f, 1, v, v']: f, 1 and v' constant, v' = d v / dt
    phi = np.zeros((3, 4, 4))
    gu = np.zeros((3, 4))
    gc = np.zeros((3, 4))
    gv0 = np.zeros(4)
    gv1 = np.zeros(4)
    for c, (kstop, stop) in enumerate(((0.0, 0.0), (kc, hi), (kc, lo))):
        a = np.zeros((8, 8))
        a[0, 1] = 1.0
        a[1, 0], a[1, 1], a[1, 4] = -k / j, -b / j, 1.0 / j
        if output == "free":
            dstop = dc if kstop else 0.0
            a[0, 3] = -1.0
            a[2, 3] = 1.0
            a[3, 0], a[3, 2], a[3, 3], a[3, 5] = k / jl, -kstop / jl, -(bl + dstop) / jl, kstop * stop / jl
        elif output == "prescribed":
            a[0, 6] = -1.0
            a[2, 6] = 1.0
            a[6, 7] = 1.0
        e = _expm(a * h)
        phi[c], gu[c], gc[c] = e[:4, :4], e[:4, 4], e[:4, 5]
        if output == "prescribed" and c == 0:
            gv0, gv1 = e[:4, 6] - e[:4, 7] / h, e[:4, 7] / h
        if output != "free":
            phi[1:], gu[1:], gc[1:] = phi[0], gu[0], gc[0]
            break
    return {"phi": phi, "gu": gu, "gc": gc, "gv0": gv0, "gv1": gv1}


# ----------------------------------------------------------------- a run

#: the signals of a run, one value per controller sample (columns of the kernel's log)
SIGNALS = ("tau_k_true", "tau_k", "q_dot_true", "q_dot", "theta_ddot", "tau_m", "tau_m_applied",
           "theta", "theta_dot", "c_hat", "b_hat", "contact_torque")


def _program_arrays(prog: ControllerProgram) -> dict[str, Any]:
    law = prog.law_paths
    extra = [p for p in prog.paths if p not in law]
    ordered = list(law) + extra
    secs = [s for p in ordered for s in p.sections]
    starts = np.cumsum([0] + [len(p.sections) for p in ordered]).astype(np.int64)
    ad = prog.adaptation
    names = [p.name for p in extra]
    if ad is None:
        adapt, apar, ahat = 0, np.zeros(4), np.zeros(2)
    else:
        adapt = (2 if ad.adapt_b else 1) if ad.adapt_c else 3
        apar = np.array([ad.rho, ad.sigma, ad.lam, 1.0 / prog.sample_hz])
        ahat = np.array([ad.c0, ad.b0])
    return {
        "sos": np.array(secs, float).reshape(-1, 5) if secs else np.zeros((1, 5)),
        "sec_start": starts,
        "path_in": np.array([p.input for p in ordered], np.int64),
        "path_gain": np.array([p.gain for p in ordered], float),
        "n_law": len(law),
        "adapt": adapt,
        "apar": apar,
        "ahat": ahat,
        "i_ref": names.index("ref") if "ref" in names else 0,
        "i_rate": names.index("ref_rate") if "ref_rate" in names else 0,
        "i_der": names.index("deriv") if "deriv" in names else 0,
        "n_sections": len(secs),
    }


def _params(plant: Plant, sensors: Sensors, s: BenchSettings, sample_hz: float, drive: Drive | None) -> np.ndarray:
    """The kernel's plant, sensor and drive parameters (indices ``P_*`` of :mod:`sea_tune.bench._kernel`)."""
    from . import _kernel as K

    par = np.zeros(K.N_PAR)
    par[K.P_K] = plant.stiffness
    par[K.P_JL], par[K.P_BL] = s.load_inertia, s.load_damping
    par[K.P_KC], par[K.P_DC] = s.contact_stiffness, s.contact_damping
    par[K.P_LO], par[K.P_HI] = s.end_stops
    par[K.P_TLIM] = s.torque_limit
    par[K.P_FC], par[K.P_FS] = s.coulomb, s.breakaway
    par[K.P_VS], par[K.P_VEPS] = s.stribeck_velocity, s.friction_smoothing
    par[K.P_COG], par[K.P_COGN] = s.cogging, s.cogging_cycles
    par[K.P_RTAU] = plant.stiffness * 2 * math.pi / s.deflection_counts if s.deflection_counts else 0.0
    # one motor count per controller sample, as a velocity
    par[K.P_RQD] = 2 * math.pi / s.motor_counts if s.motor_counts else 0.0
    par[K.P_RQD] *= sample_hz
    if s.noise:
        par[K.P_SIG_T], par[K.P_SIG_Q], par[K.P_SIG_A] = (sensors.torque, sensors.motor_velocity,
                                                          sensors.output_acceleration)
    if drive is not None:
        par[K.P_KV], par[K.P_KI], par[K.P_DLIM], par[K.P_REL] = drive.kv, drive.ki, drive.limit, drive.release_at
    return par


@dataclass(frozen=True)
class Drive:
    """The impact's approach: a PI loop on the output velocity sets ``tau_d`` until a release angle.

    Parameters
    ----------
    velocity : array
        Reference output velocity at each controller sample, rad/s.
    feedforward : array
        Feed-forward torque at each sample (``J_L`` times the reference acceleration), N m.
    kv : float
        Proportional gain, N m s/rad.
    ki : float
        Integral gain, N m/rad.
    limit : float
        Largest ``|tau_d|`` the drive asks for, N m.
    release_at : float
        Output angle from which ``tau_d = 0``, rad.
    """

    velocity: np.ndarray
    feedforward: np.ndarray
    kv: float
    ki: float
    limit: float
    release_at: float


def run(program: ControllerProgram, problem: Problem, settings: BenchSettings, *, output: str,
        tau_d: np.ndarray | None = None, velocity: np.ndarray | None = None, acceleration: np.ndarray | None = None,
        drive: Drive | None = None, progress: Callable[[float], None] | None = None) -> dict[str, np.ndarray]:
    """Run controller and plant from rest.

    Parameters
    ----------
    program : ControllerProgram
    problem : Problem
        Plant and sensor noise.
    settings : BenchSettings
    output : {"locked", "prescribed", "free"}
    tau_d : array, optional
        Desired torque at each controller sample, N m (its length sets the run's).
    velocity : array, optional
        ``output="prescribed"``: the output velocity at each plant sub-step
        boundary, rad/s, ``len(tau_d) * substeps + 1`` values.
    acceleration : array, optional
        ``output="prescribed"``: the output acceleration at each controller
        sample, rad/s^2 (what the output-acceleration sensor reads).
    drive : Drive, optional
        ``output="free"``: the approach of the impact; ``tau_d`` is then the drive's command.
    progress : callable, optional
        Called with the fraction done after each chunk (of about :data:`CHUNK_S` of wall time: a signal waits
        for the compiled kernel's call to end).

    Returns
    -------
    dict
        ``SIGNALS`` and ``tau_d`` as arrays, one value per controller sample
        (sensor values are the measured ones; ``*_true`` are the plant's).
    """
    from . import _kernel as K

    if output not in OUTPUTS:
        raise ParameterError(f"output must be one of {', '.join(OUTPUTS)}, got {output!r}")
    plant, fs = problem.plant, program.sample_hz
    settings.check_steps(plant, fs)
    m = settings.substeps
    tau_d, vprof, aprof = _inputs(output, m, tau_d, velocity, acceleration, drive)
    n = int(tau_d.size)
    pa = _program_arrays(program)
    par = _params(plant, problem.sensors, settings, fs, drive)
    st = _run_state(n, pa, program, settings)
    mats = plant_matrices(plant, settings, 1.0 / (fs * m), output)  # the sub-step's exact propagators
    code = OUTPUTS.index(output)
    k, nn = 0, FIRST_CHUNK
    while k < n:
        nn, t0 = min(nn, n - k), time.perf_counter()
        K.run_chunk(k, nn, m, code, mats["phi"], mats["gu"], mats["gc"], mats["gv0"], mats["gv1"], vprof, aprof,
                    tau_d, st["noise"], par, pa["sos"], pa["sec_start"], pa["path_in"], pa["path_gain"], pa["n_law"],
                    pa["adapt"], st["apar"], pa["i_ref"], pa["i_rate"], pa["i_der"], 1 if drive is not None else 0,
                    st["x"], st["zs"], st["buf"], st["ist"], st["ahat"], st["dst"], st["out"])
        k += nn
        nn = min(4 * nn, max(FIRST_CHUNK, int(nn * CHUNK_S / max(time.perf_counter() - t0, 1e-6))))
        if progress is not None:
            progress(k / n)
    sig = {name: st["out"][:, i].copy() for i, name in enumerate(SIGNALS)}
    sig["tau_d"] = tau_d
    return sig


def _inputs(output: str, substeps: int, tau_d: np.ndarray | None, velocity: np.ndarray | None,
            acceleration: np.ndarray | None, drive: Drive | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The run's ``tau_d`` per sample, and the output's velocity and acceleration profiles, checked (see :func:`run`)."""
    if drive is not None:
        if output != "free":
            raise ParameterError("a drive moves a free output: use output='free'")
        tau_d = np.array(drive.feedforward, float)
        vprof = np.ascontiguousarray(drive.velocity, float)
        if vprof.shape != tau_d.shape:
            raise ParameterError("the drive needs a reference velocity and a feed-forward per sample")
    elif tau_d is None:
        raise ParameterError("a run needs tau_d (or a drive)")
    else:
        tau_d = np.array(tau_d, float)
        vprof = np.zeros(1)
    n, m = int(tau_d.size), substeps
    aprof = np.zeros(1)
    if output == "prescribed":
        if velocity is None or acceleration is None:
            raise ParameterError("a prescribed output needs its velocity (per sub-step) and acceleration (per sample)")
        vprof = np.ascontiguousarray(velocity, float)
        aprof = np.ascontiguousarray(acceleration, float)
        if vprof.shape != (n * m + 1,) or aprof.shape != (n,):
            raise ParameterError(f"velocity needs {n * m + 1} values (sub-step boundaries), acceleration {n}")
    return tau_d, vprof, aprof


def _run_state(n: int, pa: Mapping[str, Any], program: ControllerProgram, settings: BenchSettings) -> dict[str, np.ndarray]:
    """The kernel's arrays for a run of ``n`` samples from rest: noise, log, plant and controller states."""
    from . import _kernel as K

    rng = np.random.default_rng(settings.seed)
    apar = pa["apar"]
    apar[3] = 1.0 / program.sample_hz  # the sample period, which the drive's integral also uses
    return {
        "noise": rng.standard_normal((n, 3)) if settings.noise else np.zeros((n, 3)),
        "out": np.zeros((n, K.N_LOG)),
        "x": np.zeros(4),
        "zs": np.zeros((max(pa["n_sections"], 1), 2)),
        "buf": np.zeros(program.delay_samples),
        "ist": np.zeros(1, np.int64),
        "ahat": pa["ahat"].copy(),
        "apar": apar,
        "dst": np.zeros(2),
    }
