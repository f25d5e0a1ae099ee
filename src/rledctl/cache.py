"""Where rledctl caches what it derives from its inputs (``rledctl cache info|clear``).

One directory: ``$RLEDCTL_CACHE_DIR``, else ``$XDG_CACHE_HOME/rledctl``, else
``~/.cache/rledctl``. It holds the compiled libraries of the generated code
(:mod:`rledctl.symbolic.codegen`, keyed by the SHA-256 of the C source, compiler, flags and
CasADi version) and, under ``xacro/``, the URDFs expanded from xacro files
(:mod:`rledctl.model.xacro`, named by the SHA-256 of the expanded text), and under
``urdf-checked/`` an empty marker per URDF content that yourdfpy accepted (so the ~0.4 s of
importing it is paid once per file, not per command), and under ``export/`` the outputs of an
exported artefact's ``make`` keyed by its sources, compiler and flags
(:mod:`rledctl.export.build`).
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["cache_dir"]


def cache_dir() -> Path:
    """The cache directory (not created here)."""
    if os.environ.get("RLEDCTL_CACHE_DIR"):
        return Path(os.environ["RLEDCTL_CACHE_DIR"]).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(Path.home(), ".cache")
    return Path(base) / "rledctl"
