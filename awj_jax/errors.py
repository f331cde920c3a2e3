"""Errors a user can cause, importable without JAX (the command line catches them before JAX loads).

* :class:`~awj_jax.schema.ConfigError` (bad input, exit code 2) lives in :mod:`awj_jax.schema`;
* :class:`SimulationError` (a run stopped by a guard, exit code 3) carries a report dict;
* :class:`CheckpointError` (a checkpoint to resume from that does not fit the scene or this version, exit 2).

:class:`AwjDeprecationWarning` is the warning of a name or scene key kept for one release under its old name.
"""

from __future__ import annotations


class SimulationError(RuntimeError):
    """A run stopped: the state became non-finite, or a guard tripped. ``report``: a dict (step, time, ...)."""

    def __init__(self, message: str, report: dict | None = None):
        super().__init__(message)
        self.report = {} if report is None else report


class CheckpointError(ValueError):
    """A checkpoint that does not fit the scene (another scene, precision or particle count) or this version."""


class AwjDeprecationWarning(DeprecationWarning):
    """A name or scene key of awj_jax kept for one release under its old name. A DeprecationWarning, so Python's
    default filters hide it from a library user's program outside ``__main__``; the ``awj`` command shows each
    one once, as one line on stderr (:func:`awj_jax.cli.main`)."""
