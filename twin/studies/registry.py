"""Study name -> the module with its extra metrics (``METRICS``), ``SENSITIVITY_METRICS`` and ``report``.

Every module is imported here explicitly (the registry is the call graph); a
study file with another name gets the generic report.
"""
from __future__ import annotations

from . import (a1_slider, ch2_rig, ch3_curvature, ch3_optimal_radius, ch5_maps, ch6_rig, generic, p2_large_bore,
               p3_transport)

MODULES = {
    "a1-slider": a1_slider,
    "ch2-rig": ch2_rig,
    "ch3-curvature": ch3_curvature,
    "ch3-optimal-radius": ch3_optimal_radius,
    "ch5-maps": ch5_maps,
    "ch6-rig": ch6_rig,
    "p2-large-bore": p2_large_bore,
    "p3-transport": p3_transport,
}


def module_for(name: str):
    """The study's module; :mod:`twin.studies.generic` for a study file without one (a user's own)."""
    return MODULES.get(name, generic)


def extra_metrics(name: str) -> dict:
    """The study's own metric functions (none for a study without a module)."""
    return module_for(name).METRICS
