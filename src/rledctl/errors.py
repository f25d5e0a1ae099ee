"""The exceptions of rledctl: one small hierarchy the CLI turns into one line.

``RledError`` is the base; ``ConfigError`` is a bad user file or value (scenario,
actuator YAML, CLI option), ``ModelError`` a robot description that cannot be used,
``DivergenceError`` a simulation whose state left its configured bounds (raised by
``SimResult.raise_if_diverged``; ``simulate`` itself returns the partial result).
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
