"""The exceptions of rledctl: one small hierarchy the CLI turns into one line.

``RledError`` is the base; ``ConfigError`` is a bad user file or value (scenario,
actuator YAML, CLI option), ``ModelError`` a robot description that cannot be used,
``DivergenceError`` a simulation whose state left its configured bounds (raised by
``SimResult.raise_if_diverged``; ``simulate`` itself returns the partial result).
``Notice`` is not an error: a warning category for what rledctl decided for the user (joints
it locked, inertias it changed on request), which the CLI prints as one ``rledctl: note:``
line.
"""

from __future__ import annotations


class RledError(Exception):
    """Base class of every error rledctl raises on purpose."""


class ConfigError(RledError, ValueError):
    """A user-supplied file or value is missing, malformed or out of range."""


class ModelError(RledError, ValueError):
    """A robot description (URDF or zoo name) cannot be turned into a usable model."""


class DivergenceError(RledError, RuntimeError):
    """A closed-loop run left its bounds (NaN, |q_dot| or |I| beyond limits)."""

    def __init__(self, message: str, t: float | None = None, cause: str | None = None):
        super().__init__(message)
        self.t = t
        self.cause = cause


class Notice(UserWarning):
    """Information the user should see once: what rledctl decided for them (issued with
    ``warnings.warn(..., Notice)``; the CLI prints ``rledctl: note: <message>``)."""
