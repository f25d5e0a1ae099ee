"""Deploy: a scenario's control law exported as dependency-free C for a real-time loop.

- :func:`export_controller`: trace the law (``law.update(CASADI, ...)``, the compiled
  backend's own trace) into CasADi functions, generate C99 with CasADi's ``CodeGenerator``,
  wrap it in a small hand-written API (``<name>_init``, ``<name>_step``, ``<name>_step_ref``,
  parameters, α̂/δ̂ getters), and write a Makefile, an example ``main.c``, a timing program
  and an integrator's README (:mod:`rledctl.export.artefact`);
- :func:`verify`: build the artefact with its Makefile, load its shared library with
  ctypes and close the loop with rledctl's python plant, comparing u with the compiled
  backend's log (:mod:`rledctl.export.harness`).

This package sits beside ``studies``: it imports control/, sim/, symbolic/ and model/;
nothing below imports it. See docs/export.md.
"""

from rledctl.export.artefact import Artefact, export_controller
from rledctl.export.build import build_artefact
from rledctl.export.library import ExportedController
from rledctl.export.trace import TracedLaw, trace_law

__all__ = [
    "Artefact",
    "ExportedController",
    "TracedLaw",
    "build_artefact",
    "export_controller",
    "trace_law",
]

from rledctl.export.harness import VerifyReport, verify  # noqa: E402

__all__ += ["VerifyReport", "verify"]
