"""What every replay plot module shares: matplotlib without a display, and writing a figure whole."""
from __future__ import annotations

from pathlib import Path

from .files import atomic_output

__all__ = ["pyplot", "save"]


def pyplot():
    """matplotlib's pyplot on the Agg backend (no display needed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save(fig, plt, path: Path) -> Path:
    """Write (PNG, 110 dpi; the figures lay themselves out: constrained layout) and close a figure; returns its path."""
    try:
        with atomic_output(path) as part:
            fig.savefig(part, dpi=110, format="png")
    finally:
        plt.close(fig)
    return path
