"""The internal reference traced into C: ``<name>_reference(t) -> (q_d, q̇_d, q̈_d, q_d⁽³⁾)``.

:func:`reference_function` traces a :class:`~rledctl.model.trajectory.Sinusoid` or
:class:`~rledctl.model.trajectory.PointToPoint` with the operations of ``evaluate`` in the
same order, so the C reference is the NumPy one to the last bit wherever libm's sin/cos are
NumPy's; any other trajectory gets none (the C then has only ``_step_ref``).
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

__all__ = ["reference_function"]


def reference_function(trajectory: Any, name: str) -> tuple[ca.Function | None, str]:
    """``<name>_ref(t) -> (q_d, qd_dot, qd_ddot, qd_dddot)`` and a note, or (None, why).

    Only the exact classes :class:`~rledctl.model.trajectory.Sinusoid` and
    :class:`~rledctl.model.trajectory.PointToPoint` are traced (a subclass may evaluate
    differently); their constants are computed with NumPy exactly as ``evaluate`` does.
    """
    from rledctl.model.trajectory import PointToPoint, Sinusoid

    t = ca.SX.sym("t")
    if type(trajectory) is Sinusoid:
        outs = _sinusoid(trajectory, t)
        note = "sinusoid q_d = offset + A·sin(2πf·t + φ)"
    elif type(trajectory) is PointToPoint:
        outs = _point_to_point(trajectory, t)
        note = (
            f"septic point-to-point through {trajectory.waypoints.shape[0]} waypoints "
            f"from t = {trajectory.t_start:g} s to {trajectory.duration:g} s"
        )
    else:
        kind = type(trajectory).__name__ if trajectory is not None else "no"
        return None, (
            f"a {kind} trajectory cannot be traced into C: only {name}_step_ref "
            "(the reference given at each sample) is generated"
        )
    outs = [ca.densify(ca.reshape(ca.SX(o), -1, 1)) for o in outs]
    fn = ca.Function(
        f"{name}_reference", [t], outs, ["t"], ["q_d", "qd_dot", "qd_ddot", "qd_dddot"]
    )
    return fn, note


def _sinusoid(traj, t):
    omega = 2.0 * np.pi * traj.frequency
    a = traj.amplitude
    c1 = a * omega  # the products evaluate() forms before multiplying by sin/cos
    c2 = -a * omega**2
    c3 = -a * omega**3
    arg = t * ca.DM(omega) + ca.DM(traj.phase)
    s, c = ca.sin(arg), ca.cos(arg)
    return ca.DM(traj.offset) + ca.DM(a) * s, ca.DM(c1) * c, ca.DM(c2) * s, ca.DM(c3) * c


def _point_to_point(traj, t):
    knots, T = traj.knots, traj.durations
    wp = traj.waypoints
    K = T.size  # segments

    def pick(values):  # the value of segment seg = clip(searchsorted(knots, t, right) − 1)
        out = ca.DM(values[0])
        for j in range(1, K):
            out = ca.if_else(t >= knots[j], ca.DM(values[j]), out)
        return out

    knot = pick(knots[:K])
    Tk = pick(T)
    T2 = pick(T**2)
    T3 = pick(T**3)
    start, end = pick(wp[:K]), pick(wp[1:])
    tau = (t - knot) / Tk
    tau = ca.if_else(tau < 0.0, 0.0, tau)  # np.clip(·, 0, 1) as in ops.clip
    tau = ca.if_else(tau > 1.0, 1.0, tau)
    t2 = tau * tau
    t3 = t2 * tau
    t4 = t3 * tau
    s = t4 * (35.0 + tau * (-84.0 + tau * (70.0 - 20.0 * tau)))
    ds = t3 * (140.0 + tau * (-420.0 + tau * (420.0 - 140.0 * tau)))
    dds = t2 * (420.0 + tau * (-1680.0 + tau * (2100.0 - 840.0 * tau)))
    ddds = tau * (840.0 + tau * (-5040.0 + tau * (8400.0 - 4200.0 * tau)))
    delta = end - start
    return (
        (1.0 - s) * start + s * end,
        delta * ds / Tk,
        delta * dds / T2,
        delta * ddds / T3,
    )
