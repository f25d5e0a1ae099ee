"""A scenario's resolved (``gains: auto``) gains written out as an explicit controller, some
changed: how the tests make a design deliberately worse (or better) than the rule's."""

from __future__ import annotations


def explicit_gains(scenario, **changes) -> dict:
    """``{"name": "hybrid", "gains": ...}``: the scenario's resolved gains, each of
    ``changes`` replaced (a value) or mapped (a callable of the old value)."""
    g = scenario.build().controller.gains
    out = {k: v for k, v in g.to_dict().items() if v is not None and k != "gamma"}
    out["gamma_sq"] = g.gamma_sq
    for k, f in changes.items():
        out[k] = f(out[k]) if callable(f) else f
    return {"name": "hybrid", "gains": out}


def times(factor: float):
    """A change for :func:`explicit_gains`: the old value (a number or a list) × ``factor``."""

    def scaled(g):
        return [factor * float(x) for x in g] if isinstance(g, (list, tuple)) else factor * g

    return scaled
