"""``rledctl ARGS`` with an observer that waits at named phases (tests/test_interrupt.py).

    python tests/phase_driver.py PAUSES MARK_FILE ARGS...

``PAUSES`` is a comma-separated list of ``phase`` or ``phase=SECONDS`` (the names of
:data:`rledctl.interrupt.PHASES`). The first time the command reaches a listed phase, the
phase is appended to ``MARK_FILE`` and the process sleeps SECONDS (default 60; 0: only the
mark), so that the test can send a signal at exactly that moment. The observer goes through
the one seam rledctl has for it (:func:`rledctl.interrupt.add_phase_observer`); rledctl
itself reads no environment variable for it.
"""

from __future__ import annotations

import sys
import time

from rledctl import interrupt
from rledctl.cli.main import main

PAUSE_SECONDS = 60.0


def pausing_observer(pauses: str, mark: str):
    wanted = {}
    for entry in pauses.split(","):
        name, _, seconds = entry.partition("=")
        if name.strip() not in interrupt.PHASES:
            raise SystemExit(f"phase_driver: unknown phase {name!r} (one of {interrupt.PHASES})")
        wanted[name.strip()] = float(seconds) if seconds else PAUSE_SECONDS
    seen: set[str] = set()

    def observe(phase: str) -> None:
        if phase not in wanted or phase in seen:
            return
        seen.add(phase)
        with open(mark, "a") as fh:
            fh.write(phase + "\n")
        deadline = time.monotonic() + wanted[phase]
        while time.monotonic() < deadline:
            time.sleep(0.05)

    return observe


if __name__ == "__main__":
    interrupt.add_phase_observer(pausing_observer(sys.argv[1], sys.argv[2]))
    sys.exit(main(sys.argv[3:]))
