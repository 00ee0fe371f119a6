"""Study name -> the module with its extra metrics (``METRICS``), ``SENSITIVITY_METRICS`` and ``report``."""
from __future__ import annotations

from . import a1_slider, ch3_optimal_radius

MODULES = {
    "a1-slider": a1_slider,
    "ch3-optimal-radius": ch3_optimal_radius,
}


def extra_metrics(name: str) -> dict:
    """The study's own metric functions (empty for an unknown name)."""
    module = MODULES.get(name)
    return module.METRICS if module is not None else {}
