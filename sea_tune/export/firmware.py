"""Firmware export: the discrete-time controller as JSON, or as a C header with a small step function.

What is exported is the bench's :class:`~sea_tune.bench.program.ControllerProgram`,
read off the implementation model, so the firmware, the bench and the
analysis run one controller.

**Coefficient layout.** Each path ``p`` (``d`` desired torque, ``t``
measured torque, ``q`` motor velocity, ``a`` output acceleration, and for
MRAC ``ref``, ``ref_rate``, ``deriv``) is ``y_p = gain_p * S_p(x_p)`` with
``S_p`` a cascade of biquads

    H(z) = (b0 + b1 z^-1 + b2 z^-2) / (1 + a1 z^-1 + a2 z^-2)

stored as rows ``{b0, b1, b2, a1, a2}`` (``a0 = 1`` dropped), run in direct
form II transposed, two states per section; the leaky integrators
(``z - a``), the filtered derivatives and the Tustin blocks are inside the
sections. The command is ``u = sum of y_p`` over the law's paths, in the
order listed, then MRAC's adaptive terms (see :mod:`sea_tune.bench.program`).
With ``cmsis=True`` the rows are CMSIS-DSP's DF1 convention,
``{b0, b1, b2, -a1, -a2}`` (the feedback coefficients negated), four states
per stage ``{x[n-1], x[n-2], y[n-1], y[n-2]}``, in single precision (MRAC's
adaptation signals and terms stay in double: they are integrated over the
whole run, where float32's coefficient rounding would drift ``c_hat``); the
header then calls ``arm_biquad_cascade_df1_f32`` when ``SEA_USE_CMSIS_DSP``
is defined and otherwise runs the same arithmetic in plain C.

``SEA_SAMPLE_HZ`` is the rate the step function must be called at;
``SEA_DELAY_SAMPLES`` is the loop delay the design assumed (it is measured
on the drive, the step function adds none).
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .._io import comment_text, json_safe
from ..bench.program import INPUTS, ControllerProgram, PathProgram
from ..errors import ParameterError

__all__ = ["ARGUMENTS", "FORMATS", "HeaderInfo", "check_prefix", "prefix_for", "to_c", "to_json"]

#: the program's path names (they become parts of C identifiers, so nothing else may)
PATH_NAMES = frozenset({"d", "t", "q", "a", "ref", "ref_rate", "deriv"})

FORMATS = ("json", "c")


def to_json(prog: ControllerProgram, *, cmsis: bool = False, meta: dict[str, Any] | None = None) -> str:
    """The program as a JSON document (layout in the module docstring)."""
    doc: dict[str, Any] = {"format": "sea_tune controller 1", **(meta or {}), **prog.to_dict(),
                           "section_layout": "b0, b1, b2, a1, a2 (a0 = 1); direct form II transposed",
                           "inputs": list(INPUTS)}
    if cmsis:
        doc["cmsis_df1"] = {p.name: [c for s in p.sections for c in (s[0], s[1], s[2], -s[3], -s[4])]
                            for p in prog.paths}
        doc["cmsis_layout"] = "per stage b0, b1, b2, -a1, -a2 (CMSIS-DSP arm_biquad_cascade_df1_f32)"
    return json.dumps(json_safe(doc), indent=2)


def _lit(x: float, single: bool) -> str:
    r = repr(float(x))
    if single:
        return f"{r}f" if ("e" in r or "." in r) else f"{r}.0f"
    return r if ("e" in r or "." in r or "inf" in r or "nan" in r) else f"{r}.0"


#: C keywords (C89 to C11): never a prefix, so never half of an identifier the header defines
C_KEYWORDS = frozenset(
    "auto break case char const continue default do double else enum extern float for goto if inline int long "
    "register restrict return short signed sizeof static struct switch typedef union unsigned void volatile while "
    "_Bool _Complex _Imaginary _Alignas _Alignof _Atomic _Generic _Noreturn _Static_assert _Thread_local".split())
_PREFIX = re.compile(r"[A-Za-z][A-Za-z0-9_]{0,30}")
#: the sensor arguments of the step function: name, meaning and unit (the inputs, in order)
ARGUMENTS = (("tau_d", "desired torque", "N m"), ("tau_k", "measured spring (interaction) torque", "N m"),
             ("q_dot", "measured motor velocity", "rad/s"), ("theta_ddot", "measured output acceleration", "rad/s^2"))


def check_prefix(prefix: str) -> str:
    """``prefix`` if it is a C identifier the header can build its names from, else :class:`ParameterError`."""
    if not isinstance(prefix, str) or not _PREFIX.fullmatch(prefix) or "__" in prefix or prefix in C_KEYWORDS:
        raise ParameterError(
            f"--prefix {comment_text(prefix, 40)!r} is not a usable C identifier: give 1 to 31 letters, digits and "
            "single underscores, starting with a letter, not a C keyword (e.g. --prefix pd_dob)")
    return prefix


def prefix_for(path: str | None) -> str:
    """The default prefix: the output file's stem as a C identifier (``pd-dob.h`` -> ``pd_dob``); ``sea`` without one."""
    if not path:
        return "sea"
    stem = re.sub(r"[^A-Za-z0-9]+", "_", Path(path).name.split(".")[0]).strip("_")[:31].strip("_")
    if not stem or not stem[0].isalpha():
        stem = ("sea_" + stem)[:31].strip("_") if stem else "sea"
    return stem if stem not in C_KEYWORDS else f"sea_{stem}"


def to_c(prog: ControllerProgram, *, cmsis: bool = False, prefix: str = "sea", meta: dict[str, Any] | None = None,
         info: HeaderInfo | None = None) -> str:
    """A self-contained C99 header: coefficients, state, ``<prefix>_init``, ``_reset``, ``_set_output_limit``, ``_step``.

    ``<prefix>_step(state, tau_d, tau_k, q_dot, theta_ddot)`` returns the motor
    torque command for this sample (N m), from the desired torque and the
    measured torque, motor velocity and output acceleration (SI units).
    Every name the header defines starts with ``prefix`` (its upper-case
    form for macros), so two headers go in one translation unit. Nothing
    from input text reaches the header except through :func:`comment_text`
    in comments; numbers are written as C literals of finite floats.
    """
    h = _Header(prog, cmsis, check_prefix(prefix))
    lines = (_preamble(h, meta, info or HeaderInfo()) + _coefficients(h) + _state(h) + _init(h) + _cascades(h)
             + _step(h))
    return "\n".join(lines + [f"#endif /* {h.P}_H */", ""])


@dataclass(frozen=True)
class HeaderInfo:
    """What the header's comment states besides the program (every text goes through :func:`comment_text`).

    Attributes
    ----------
    filename : str or None
        The file written (its name is the first comment's first word).
    version : str
        The sea_tune version.
    gains : dict
        The gains the program was built from.
    certificate : dict or None
        :meth:`~sea_tune.export.certify.FlashedCertificate.to_dict` of the exported coefficients.
    warnings : tuple of str
        Printed loudly at the top (e.g. an export forced past a refusal).
    """

    filename: str | None = None
    version: str = ""
    gains: dict[str, float] = field(default_factory=dict)
    certificate: dict[str, Any] | None = None
    warnings: tuple[str, ...] = ()


class _Header:
    """What every part of the header needs: the paths in order, and each one's arithmetic (DF1 float or DF2T double)."""

    def __init__(self, prog: ControllerProgram, cmsis: bool, prefix: str) -> None:
        self.prog, self.cmsis, self.prefix, self.P = prog, cmsis, prefix, prefix.upper()
        self.real = "float" if cmsis else "double"
        self.law = prog.law_paths
        self.paths = list(self.law) + [p for p in prog.paths if p not in self.law]
        for p in self.paths:  # names become C identifiers: only the program's own
            if p.name not in PATH_NAMES or not all(math.isfinite(c) for s in p.sections for c in s) \
                    or not math.isfinite(p.gain):
                raise ParameterError(f"internal: path {comment_text(p.name, 20)!r} is not a finite program path")
        # MRAC's adaptation signals run in double DF2T even in the CMSIS variant: the adaptation integrates
        # them for the whole run, where float32 coefficient rounding would drift c_hat
        self.df1 = {i: cmsis and p in self.law for i, p in enumerate(self.paths)}
        self.kind = {i: ("float" if self.df1[i] else "double") for i in self.df1}
        self.per = {i: (4 if self.df1[i] else 2) for i in self.df1}
        self.used = sorted({p.input for p in self.paths})

    def states(self, i: int) -> int:
        """Length of path ``i``'s state array."""
        return max(self.per[i] * len(self.paths[i].sections), 1)

    def integrators(self) -> list[tuple[int, int]]:
        """(path, state index) of every state of the law's leaky-integrator sections (pole at the leak)."""
        a = self.prog.integrator_leak
        out = []
        for i, p in enumerate(self.paths):
            if p not in self.law:
                continue
            for m, (_, _, b2, a1, a2) in enumerate(p.sections):
                if b2 == 0.0 and a2 == 0.0 and abs(-a1 - a) <= 1e-12:
                    out += [(i, self.per[i] * m + j) for j in range(self.per[i])]
        return out


def _describe(h: _Header, info: HeaderInfo) -> list[str]:
    """The comment's lines after the first: standard, rate, arguments, gains, certificate."""
    prog, P, pre = h.prog, h.P, h.prefix
    out = [" * Needs C99 (static inline, declarations in for loops); no library"
           + (" (CMSIS-DSP with SEA_USE_CMSIS_DSP defined)." if h.cmsis else "."),
           f" * Call {pre}_step once per sample at {P}_SAMPLE_HZ = {_lit(prog.sample_hz, False)} Hz; the design",
           f" * assumed {P}_DELAY_SAMPLES = {prog.delay_samples} sample(s) from sampling to the torque reaching the motor.",
           f" * {h.real} {pre}_step({pre}_state *st, tau_d, tau_k, q_dot, theta_ddot) returns the motor torque",
           " * command for this sample, N m (clamped to the output limit when one is set). Arguments:"]
    for j, (name, what, unit) in enumerate(ARGUMENTS):
        out.append(f" *   {name}: {what}, {unit}" + ("" if j in h.used else f"; not used by {comment_text(prog.controller, 40)} (pass 0)"))
    out += [f" * {pre}_init: zero state, no output limit. {pre}_reset: zero state, keeps the limit.",
            f" * {pre}_set_output_limit(st, limit): |u| <= limit (N m) when limit > 0 (off by default);",
            " *   while the command is clamped, the leaky integrators keep their state (anti-windup).",
            " *",
            f" * sea_tune {comment_text(info.version, 40)}; gains:"]
    out += [f" *   {comment_text(k, 40)} = {_lit(float(v), False)}" for k, v in info.gains.items()]
    out += _certificate_lines(info.certificate)
    return out


def _certificate_lines(cert: dict[str, Any] | None) -> list[str]:
    if cert is None:
        return [" * certificate: not re-checked for these coefficients"]
    band = cert["band_hz"]
    return [f" * certificate of these coefficients ({comment_text(cert['precision'], 10)}, rounded as written here):",
            f" *   stable (exact Schur) = {bool(cert['stable'])}, spectral radius = {cert['spectral_radius']:.17g}",
            f" *   passive on {band[0]:g} to {band[1]:g} Hz (proved) = {bool(cert['passive'])}, "
            f"min Re Z = {cert['min_re_z']:.6g} N m s/rad at {cert['min_re_z_hz']:.6g} Hz"]


def _preamble(h: _Header, meta: dict[str, Any] | None, info: HeaderInfo) -> list[str]:
    """The header comment, the include guard, CMSIS's include and the rate and delay macros."""
    prog, P = h.prog, h.P
    name = comment_text(info.filename or f"{h.prefix}.h", 80)
    lines = [f"/* {name}: {comment_text(prog.controller, 40)} torque controller, exported by sea_tune (sea-tune export).",
             " *"]
    for w in info.warnings:
        lines.append(f" * WARNING: {comment_text(w, 400)}")
    if info.warnings:
        lines.append(" *")
    lines += _describe(h, info) + [
        " *",
        " * u = sum over the paths of gain * S(x), each S a cascade of biquads",
        " * (b0 + b1 z^-1 + b2 z^-2) / (1 + a1 z^-1 + a2 z^-2);",
        (" * rows are CMSIS-DSP DF1 stages {b0, b1, b2, -a1, -a2}, states {x1, x2, y1, y2}, float."
         if h.cmsis else " * rows are {b0, b1, b2, a1, a2}, direct form II transposed, two states per section, double."),
    ]
    for k, v in (meta or {}).items():
        lines.append(f" * {comment_text(k, 40)}: {comment_text(v)}")
    lines += [" */", f"#ifndef {P}_H", f"#define {P}_H", ""]
    if h.cmsis:
        lines += ["#ifdef SEA_USE_CMSIS_DSP", '#include "arm_math.h"', "#endif", ""]
    return lines + [
        f"#define {P}_SAMPLE_HZ {_lit(prog.sample_hz, False)}",
        f"#define {P}_DELAY_SAMPLES {prog.delay_samples}  /* loop delay the design assumes; not added here */",
        f"#define {P}_INTEGRATOR_LEAK {_lit(prog.integrator_leak, False)}",
        f"#define {P}_TORQUE_DERIVATIVE_FILTER_HZ {_lit(prog.torque_derivative_filter_hz, False)}",
        "",
    ]


def _coefficients(h: _Header) -> list[str]:
    """One coefficient array per path (DF1 rows with the feedback coefficients negated)."""
    lines = []
    for i, p in enumerate(h.paths):
        rows = [s if not h.df1[i] else (s[0], s[1], s[2], -s[3], -s[4]) for s in p.sections]
        body = ", ".join(_lit(c, h.df1[i]) for s in rows for c in s) or _lit(0.0, h.df1[i])
        lines.append(f"/* path {p.name}: input {INPUTS[p.input]}, {len(rows)} section(s) */")
        lines.append(f"static const {h.kind[i]} {h.P}_P{i}_COEFFS[{max(5 * len(rows), 1)}] = {{{body}}};")
    return lines + [""]


def _state(h: _Header) -> list[str]:
    """The state struct: each path's states (and CMSIS instance), and MRAC's adaptive terms."""
    lines = ["typedef struct {"]
    for i, _ in enumerate(h.paths):
        lines.append(f"    {h.kind[i]} p{i}[{h.states(i)}];")
        if h.df1[i]:
            lines += ["#ifdef SEA_USE_CMSIS_DSP", f"    arm_biquad_casd_df1_inst_f32 i{i};", "#endif"]
    # MRAC's adaptive terms stay in double: their per-sample increments are below float32's resolution,
    # so a float c_hat would not adapt as designed
    return lines + ["    double c_hat, b_hat;", f"    {h.real} limit;  /* output limit, N m; 0 is none */",
                    f"}} {h.prefix}_state;", ""]


def _init(h: _Header) -> list[str]:
    """``_reset`` (states zeroed, CMSIS set up, adaptive terms at their start), ``_init`` and ``_set_output_limit``."""
    ad, pre = h.prog.adaptation, h.prefix
    lines = [f"static inline void {pre}_reset({pre}_state *st)", "{"]
    for i, p in enumerate(h.paths):
        lines.append(f"    for (int j = 0; j < {h.states(i)}; ++j) st->p{i}[j] = 0;")
        if h.df1[i] and p.sections:
            lines += ["#ifdef SEA_USE_CMSIS_DSP",
                      f"    arm_biquad_cascade_df1_init_f32(&st->i{i}, {len(p.sections)}, {h.P}_P{i}_COEFFS, st->p{i});",
                      "#endif"]
    lines.append(f"    st->c_hat = {_lit(ad.c0 if ad else 0.0, False)};")
    lines.append(f"    st->b_hat = {_lit(ad.b0 if ad else 0.0, False)};")
    return lines + ["}", "",
                    f"static inline void {pre}_init({pre}_state *st)", "{", "    st->limit = 0;",
                    f"    {pre}_reset(st);", "}", "",
                    "/* |u| <= limit (N m) when limit > 0; 0 or less turns the limit off */",
                    f"static inline void {pre}_set_output_limit({pre}_state *st, {h.real} limit)", "{",
                    "    st->limit = limit > 0 ? limit : 0;", "}", ""]


def _cascades(h: _Header) -> list[str]:
    """The cascade functions: DF2T in double, and DF1 in float for the CMSIS variant."""
    lines = [
        f"static inline double {h.prefix}_cascade(const double *c, double *s, int n, double x)",
        "{",
        "    for (int i = 0; i < n; ++i, c += 5) {",
        "        double *z = s + 2 * i;",
        "        double y = c[0] * x + z[0];",
        "        z[0] = c[1] * x - c[3] * y + z[1];",
        "        z[1] = c[2] * x - c[4] * y;",
        "        x = y;",
        "    }",
        "    return x;",
        "}",
        "",
    ]
    if h.cmsis:
        lines += [
            f"static inline float {h.prefix}_cascade_df1(const float *c, float *s, int n, float x)",
            "{",
            "    for (int i = 0; i < n; ++i, c += 5) {",
            "        float *z = s + 4 * i;",
            "        float y = c[0] * x + c[1] * z[0] + c[2] * z[1] + c[3] * z[2] + c[4] * z[3];",
            "        z[1] = z[0]; z[0] = x; z[3] = z[2]; z[2] = y;",
            "        x = y;",
            "    }",
            "    return x;",
            "}",
            "",
        ]
    return lines


def _step(h: _Header) -> list[str]:
    """``<prefix>_step``: the paths summed into the command, then MRAC's adaptive terms and laws."""
    real, prefix = h.real, h.prefix
    lines = [f"static inline {real} {prefix}_step({prefix}_state *st, {real} tau_d, {real} tau_k, {real} q_dot, "
             f"{real} theta_ddot)", "{",
             f"    const {real} in[4] = {{tau_d, tau_k, q_dot, theta_ddot}};",
             f"    {real} u = 0;"]
    if h.cmsis:
        lines.append("    float v;")
    integ = h.integrators()
    for n, (i, j) in enumerate(integ):  # anti-windup: the integrators' states before this sample
        lines.append(f"    const {h.kind[i]} w{n} = st->p{i}[{j}];")
    for i, p in enumerate(h.paths):
        lines += _path_step(h, i, p) if h.df1[i] else _path_step_double(h, i, p)
    return lines + _adaptation_step(h) + _saturation(h, integ) + ["    return u;", "}", ""]


def _saturation(h: _Header, integ: list[tuple[int, int]]) -> list[str]:
    """The optional output limit; while clamped the leaky integrators keep their state (conditional integration)."""
    lines = ["    if (st->limit > 0 && (u > st->limit || u < -st->limit)) {"]
    lines += [f"        st->p{i}[{j}] = w{n};" for n, (i, j) in enumerate(integ)]
    return lines + ["        u = u > 0 ? st->limit : -st->limit;", "    }"]


def _path_step_double(h: _Header, i: int, p: PathProgram) -> list[str]:
    """A path in double DF2T (every path of the double variant; MRAC's signals in both)."""
    n = len(p.sections)
    x = f"(double)in[{p.input}]" if h.cmsis else f"in[{p.input}]"
    call = f"{h.prefix}_cascade({h.P}_P{i}_COEFFS, st->p{i}, {n}, {x})" if n else x
    lines = [f"    const double s_{p.name} = {_lit(p.gain, False)} * {call};  /* path {p.name} */"]
    return lines + (["    u += s_" + p.name + ";"] if p in h.law else [])


def _path_step(h: _Header, i: int, p: PathProgram) -> list[str]:
    """A path of the CMSIS variant's law in float DF1 (CMSIS-DSP's call, or the same arithmetic in plain C)."""
    n = len(p.sections)
    if n == 0:
        lines = [f"    v = {_lit(p.gain, True)} * in[{p.input}];  /* path {p.name} */"]
    else:
        lines = ["#ifdef SEA_USE_CMSIS_DSP", f"    arm_biquad_cascade_df1_f32(&st->i{i}, &in[{p.input}], &v, 1);",
                 "#else", f"    v = {h.prefix}_cascade_df1({h.P}_P{i}_COEFFS, st->p{i}, {n}, in[{p.input}]);", "#endif",
                 f"    v = {_lit(p.gain, True)} * v;  /* path {p.name} */"]
    return lines + ["    u += v;"]


def _adaptation_step(h: _Header) -> list[str]:
    """MRAC's adaptive terms, then its adaptation laws (forward Euler), in double; nothing for another law."""
    ad, real = h.prog.adaptation, h.real
    if ad is None:
        return []
    g = (1.0 / h.prog.sample_hz) * ad.rho
    lines = [
        "    /* MRAC: adaptive terms, then the adaptation laws (forward Euler), in double */",
        "    const double tk = tau_k, sd = s_deriv;",
        f"    u += ({real})(st->c_hat * tk);" if h.cmsis else "    u += st->c_hat * tk;",
        f"    u += ({real})(st->b_hat * sd);" if h.cmsis else "    u += st->b_hat * sd;",
    ]
    if ad.adapt_c:
        lines += [
            f"    const double e = (sd - s_ref_rate) + {_lit(ad.lam, False)} * (tk - s_ref);",
            f"    const double c_new = st->c_hat - {_lit(g, False)} * (e * tk + {_lit(ad.sigma, False)} * st->c_hat);",
        ]
        if ad.adapt_b:
            lines.append(f"    st->b_hat = st->b_hat - {_lit(g, False)} * (e * sd + {_lit(ad.sigma, False)} * st->b_hat);")
        lines.append("    st->c_hat = c_new;")
    return lines
