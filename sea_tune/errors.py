"""Typed errors raised by sea_tune.

Every error a user can cause is a subclass of :class:`SeaTuneError`, itself a
:class:`ValueError`, so callers can catch one type and the CLI can report it
without a traceback.
"""

from __future__ import annotations


class SeaTuneError(ValueError):
    """Base class of every user-facing error in sea_tune."""


class ParameterError(SeaTuneError):
    """A physical parameter, gain or setting is invalid (non-finite, out of range, wrong type)."""


class ProblemFileError(SeaTuneError):
    """A problem file cannot be read, or has unknown, missing or ill-typed keys."""


class UnknownControllerError(SeaTuneError):
    """A controller name is not in the registry."""


class UnattainableTargetError(SeaTuneError):
    """A target (bandwidth, damping ratio) cannot be met by the requested tuning rule."""


class PhysicalLimitError(UnattainableTargetError):
    """No design of the controller can meet the target on this actuator: a physical limit, named with its figures.

    Found before solving, so the command line reports it as a failed tuning
    (exit 1, status ``infeasible``), not as a mistake in the input (exit 2).
    """


class OutputError(SeaTuneError):
    """A result file cannot be written: the path is refused, or the operating system failed."""
