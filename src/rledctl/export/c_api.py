"""The exported C API's vocabulary, shared by every generated file and the README.

Its return codes (:data:`ERRORS`), what the measurements, parameters and gains mean
(:data:`INPUT_DOC`, :data:`PARAM_DOC`, :data:`GAIN_DOC`), where an export came from
(:class:`Description`), the blocks of the opaque state (:class:`Layout`) and the C argument
order of the measurements (:func:`inputs_in_c_order`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from rledctl.export.trace import TracedLaw

__all__ = [
    "ERRORS",
    "GAIN_DOC",
    "INPUT_DOC",
    "PARAM_DOC",
    "Description",
    "Layout",
    "inputs_in_c_order",
]

#: Return codes of the C API: (suffix, value, meaning).
ERRORS = (
    ("OK", 0, "success"),
    ("ERR_NULL", -1, "a required pointer argument is NULL"),
    ("ERR_SIZE", -2, "state buffer of the wrong size, or a vector of the wrong length"),
    (
        "ERR_NOT_INIT",
        -3,
        "the state was not initialised by _init / _init_ref (or is another export's)",
    ),
    ("ERR_SAMPLE", -4, "k is neither the current sample (repeat) nor the next one"),
    ("ERR_NONFINITE", -5, "u is not finite (a NaN/inf input or an overflow); u is still written"),
    ("ERR_VALUE", -6, "a gain is out of range (gamma, boundary_layer must be > 0)"),
    ("ERR_EVAL", -7, "the generated function reported an error"),
)

#: The measurements in C argument order: (name, unit, meaning).
INPUT_DOC = {
    "q": ("rad (m for prismatic joints)", "measured joint positions q_k"),
    "I": ("A", "measured motor currents I_k"),
    "q_dot": ("rad/s (m/s)", "measured joint velocities (only laws that declare it)"),
}
_INPUT_ORDER = ("q", "I", "q_dot")

#: What the parameters of the built-in laws mean (README and header comments).
PARAM_DOC = {
    "e_aTs": "exp(-2 gamma Ts): the w_bar filter of eq. (8) over one sample",
    "c_hold": "eq. (8) exact over Ts: weight of q_tilde_{k-1}",
    "c_ramp": "eq. (8) exact over Ts: weight of the increment of q_tilde",
    "gamma_sq": "gamma^2 of eq. (7)",
    "w_bar0": "w_bar(0) = w_bar0 * q_tilde(0) (-gamma^2: w(0) = 0; 0: w_bar(0) = 0)",
    "Ts_over_gamma": "Ts / gamma (the integral of z over a sample, eq. (10))",
    "kappa": "kappa of eqs. (6), (10)",
    "sigma": "sigma, the adaptation gain of eq. (9) (0: no adaptation)",
    "theta_min": "lower bounds of Pi, eq. (11), one per alpha_hat entry",
    "theta_max": "upper bounds of Pi, eq. (11), one per alpha_hat entry",
    "minus_g2_Gamma": "-gamma^2 Gamma per joint, eq. (13) [A/rad]",
    "g2_Gamma_g2_kappa": "gamma^2 Gamma (gamma^2 + kappa) per joint, eq. (6)",
    "L0": "nominal armature inductance per joint [H], eq. (17)",
    "R0": "nominal armature resistance per joint [Ohm], eq. (17)",
    "Ke0": "nominal back-EMF constant per joint [V s/rad], eq. (17)",
    "eta_Ts": "eta * Ts: the delta_hat adaptation of eqs. (18)-(20) per sample",
    "inv_eps": "1/epsilon of the boundary layer sat(I_tilde/epsilon) [1/A]",
    "u_max": "voltage limit per joint, |u| <= u_max [V]",
    "two_g3_Gamma": "2 gamma^3 Gamma per joint, eq. (15)",
    "two_gamma": "2 gamma",
    "gamma": "gamma",
    "g2_Gamma": "gamma^2 Gamma per joint",
    "Ts": "the sample period Ts [s] (of the backward difference)",
    "Kp": "position gain per joint [1/s^2]",
    "Kd": "velocity gain per joint [1/s]",
    "KN": "torque constant per joint [N m/A]",
    "R": "armature resistance per joint [Ohm]",
    "Ke": "back-EMF constant per joint [V s/rad]",
    "L_wc": "L * omega_c per joint: the current loop's gain [Ohm]",
}

#: What the raw gains of the gains map mean.
GAIN_DOC = {
    "gamma": "gamma > 0 of eqs. (6)-(15)",
    "kappa": "kappa of eqs. (6), (10)",
    "Gamma": "Gamma per joint [A/rad]",
    "sigma": "sigma >= 0, adaptation gain of eq. (9)",
    "eta": "eta_1..3 >= 0 of eqs. (18)-(20)",
    "boundary_layer": "epsilon > 0 [A] of sat(I_tilde/epsilon)",
    "zero_w": "1: w_bar(0) = -gamma^2 q_tilde(0) (w(0) = 0); 0: w_bar(0) = 0",
}

_HEADER_SLOTS = 4  # magic, k, first (of the state x_before), reserved


@dataclass(frozen=True)
class Description:
    """Where an export came from (for the comments, README and manifest)."""

    scenario: str
    law: str
    robot: str
    joint_names: tuple[str, ...]
    joint_types: tuple[str, ...]
    Ts: float
    alpha_names: tuple[str, ...] = ()
    trajectory: str = ""
    version: str = ""
    extra: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Layout:
    """Offsets of the blocks of ``<name>_state.opaque_`` (doubles)."""

    x: int
    xb: int
    p: int
    u: int
    I_d: int
    alpha: int
    delta: int
    w: int
    doubles: int
    magic: int

    @classmethod
    def of(cls, tl: TracedLaw, magic: int, work: int = 0) -> Layout:
        """The layout of ``tl``'s state with ``work`` doubles of CasADi work vector last."""
        x = _HEADER_SLOTS
        xb = x + tl.nx
        p = xb + tl.nx
        u = p + tl.np_
        I_d = u + tl.n
        alpha = I_d + tl.n
        delta = alpha + tl.n_alpha
        w = delta + tl.n_delta
        end = w + int(work)
        return cls(x, xb, p, u, I_d, alpha, delta, w, max(end, _HEADER_SLOTS + 1), magic)


def inputs_in_c_order(tl: TracedLaw) -> tuple[str, ...]:
    """The declared measurements in C argument order (q, I, q_dot; only those declared)."""
    return tuple(k for k in _INPUT_ORDER if k in tl.inputs)


def _c_comment(text: str) -> str:
    return text.replace("*/", "* /")


def _meas_args(tl: TracedLaw, suffix: str = "") -> str:
    M = tl.name.upper()
    return ", ".join(f"const double {k}{suffix}[{M}_N]" for k in inputs_in_c_order(tl))
