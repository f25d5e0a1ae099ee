"""The record of ``rledctl check``: :class:`Finding` and :class:`CheckReport`, and the
number formatting the findings' messages share (:func:`_vec`, :func:`_show`, :func:`_s`,
:func:`_complex`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rledctl.sim.results import jsonable

__all__ = ["LEVELS", "CheckReport", "Finding"]


LEVELS = ("pass", "warn", "fail")


@dataclass(frozen=True)
class Finding:
    """One checked item: ``level`` is ``"pass"``, ``"warn"`` or ``"fail"``.

    ``value`` and ``bound`` are the compared numbers (units in ``message``; None if the
    item has none); ``details`` holds further numbers for ``--json``.
    """

    name: str
    level: str
    value: Any
    bound: Any
    message: str
    details: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.level not in LEVELS:
            raise ValueError(f"Finding.level must be one of {LEVELS}, got {self.level!r}")

    def to_dict(self) -> dict[str, Any]:
        """JSON-able fields (arrays as lists, non-finite numbers as strings)."""
        return jsonable(
            {
                "name": self.name,
                "level": self.level,
                "value": self.value,
                "bound": self.bound,
                "message": self.message,
                "details": self.details,
            }
        )


@dataclass
class CheckReport:
    """The findings of :func:`check_scenario`; ``ok`` is True when none is ``"fail"``."""

    scenario: str
    path: str | None
    controller: str
    findings: list[Finding]
    wall_time_s: float = 0.0

    @property
    def ok(self) -> bool:
        return all(f.level != "fail" for f in self.findings)

    def counts(self) -> dict[str, int]:
        """Number of findings per level."""
        return {lv: sum(f.level == lv for f in self.findings) for lv in LEVELS}

    def finding(self, name: str) -> Finding:
        """The finding called ``name`` (KeyError if absent)."""
        for f in self.findings:
            if f.name == name:
                return f
        raise KeyError(f"no finding '{name}' (have: {', '.join(f.name for f in self.findings)})")

    def to_dict(self) -> dict[str, Any]:
        """JSON-able report: scenario, controller, ok, counts and every finding."""
        return jsonable(
            {
                "scenario": self.scenario,
                "path": self.path,
                "controller": self.controller,
                "ok": self.ok,
                "counts": self.counts(),
                "wall_time_s": self.wall_time_s,
                "findings": [f.to_dict() for f in self.findings],
            }
        )

    def format(self) -> str:
        """Human-readable text: a header, one line per finding, a summary line."""
        where = f" ({self.path})" if self.path else ""
        lines = [f"check {self.scenario}{where}, controller {self.controller}"]
        width = max((len(f.name) for f in self.findings), default=0)
        for f in self.findings:
            text = " ".join(f.message.split())  # one line, whatever the message holds
            lines.append(f"  {f.level.upper():4s}  {f.name.ljust(width)}  {text}")
        c = self.counts()
        verdict = "ok" if self.ok else "FAILED"
        lines.append(
            f"{verdict}: {c['pass']} pass, {c['warn']} warn, {c['fail']} fail "
            f"({self.wall_time_s:.2f} s)"
        )
        return "\n".join(lines)


def _show(x) -> str:
    if isinstance(x, (str, bool)) or x is None:
        return str(x)
    return _vec(x)


def _vec(a) -> str:
    a = np.atleast_1d(np.asarray(a, float))
    a = np.where(np.abs(a) < 1e-12, 0.0, a)
    return "(" + ", ".join(f"{x:.3g}" for x in a) + ")" if a.size > 1 else f"{a[0]:.3g}"


def _s(s: complex) -> str:
    s = complex(s)
    if abs(s.imag) < 1e-9:
        return f"{s.real:+.4g}"
    return f"{s.real:+.4g} ± {abs(s.imag):.4g}j"


def _complex(s: complex) -> list[float]:
    return [float(complex(s).real), float(complex(s).imag)]
