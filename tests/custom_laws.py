"""A user's plugin file, outside rledctl: it registers the example law
:class:`rledctl.control.examples.PDCurrent` (PD + Φa inverse dynamics + a proportional current
loop, velocity-free) as ``pd_current``. Loaded by the tests as a plugin
(``controller: {plugin: custom_laws.py, name: pd_current}``), so a sweep's workers find it.
"""

from __future__ import annotations

from rledctl.control.examples import register_pd_current

register_pd_current("pd_current")
