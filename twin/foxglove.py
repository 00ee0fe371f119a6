"""What Foxglove (and Lichtblick) need beyond the JSON channels: the liner as a Grid, and a layout.

- :class:`GridGeometry` / :func:`grid_message`: an array field (the liner film
  over the liner heights) as a ``foxglove.Grid`` message: one column of cells,
  one per element, in the x-y plane of the frame ``liner`` with y = minus the
  height below TDC (so TDC is at the top), the deepest cell first. Its one
  field ``h`` is FLOAT32 in the unit of the recorded array (m). Foxglove's 3D
  panel colours it (colour map, min/max in the layout) and it changes as the
  file plays.
- :func:`layout`: a Foxglove layout (JSON) for a recording: plots of the films,
  friction, oil volumes and consumption, the liner grid in a 3D panel, the raw
  messages and the log. ``twin replay FILE --foxglove-layout`` writes it next
  to the recording; ``twin/foxglove_layout.json`` is the one of the default
  scenario (4 rings), shipped for Foxglove users without the twin.
"""
from __future__ import annotations

import base64
import math
import struct
from dataclasses import dataclass

__all__ = ["GridGeometry", "grid_message", "layout", "FLOAT32"]

#: ``foxglove.NumericType`` of a 32-bit float.
FLOAT32 = 7
_IDENTITY = {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}


@dataclass(frozen=True)
class GridGeometry:
    """Where the cells of a grid are: ``n`` cells of height ``dy`` [m], the deepest at ``y_end`` [m].

    Parameters
    ----------
    y_first, y_last : float
        Depths of the first and last cell centres below TDC. [m]
    n : int
        Number of cells (array elements).
    """

    y_first: float
    y_last: float
    n: int

    @classmethod
    def of(cls, positions) -> "GridGeometry":
        """The geometry of equally spaced cell centres ``positions`` [m] (raises ValueError if they are not)."""
        ys = [float(y) for y in positions]
        n = len(ys)
        if n < 2 or not all(math.isfinite(y) for y in ys):
            raise ValueError(f"a grid needs two or more finite positions, got {n}")
        dy = (ys[-1] - ys[0]) / (n - 1)
        worst = max(abs(y - (ys[0] + j * dy)) for j, y in enumerate(ys))
        if not dy > 0 or worst > 1e-6 * abs(dy):
            raise ValueError("the grid positions must increase in equal steps "
                             f"(first {ys[0]:g} m, last {ys[-1]:g} m, {n} cells; off by up to {worst:.3g} m)")
        return cls(ys[0], ys[-1], n)

    @property
    def dy(self) -> float:
        """Cell height. [m]"""
        return (self.y_last - self.y_first) / (self.n - 1)

    def frame(self, frame_id: str) -> dict:
        """The fixed part of every grid message (pose, cell size, layout of ``data``)."""
        dy = self.dy
        width = 0.1 * (self.y_last - self.y_first + dy)
        return {"frame_id": frame_id,
                "pose": {"position": {"x": -0.5 * width, "y": -(self.y_last + 0.5 * dy), "z": 0.0},
                         "orientation": dict(_IDENTITY)},
                "column_count": 1, "cell_size": {"x": width, "y": dy}, "row_stride": 4, "cell_stride": 4,
                "fields": [{"name": "h", "offset": 0, "type": FLOAT32}]}


def grid_message(log_ns: int, values, frame: dict) -> dict:
    """A ``foxglove.Grid`` message of ``values`` (top of the liner first) at log time ``log_ns``.

    ``frame`` is :meth:`GridGeometry.frame`; the rows go deepest first, so
    ``values`` are written in reverse order, little-endian FLOAT32 (NaN stays NaN).
    """
    data = struct.pack(f"<{len(values)}f", *reversed(values))
    message = {"timestamp": {"sec": log_ns // 1_000_000_000, "nsec": log_ns % 1_000_000_000}}
    message.update(frame)
    message["data"] = base64.b64encode(data).decode("ascii")
    return message


def _plot(title: str, paths: list[tuple[str, str]], y_label: str) -> dict:
    return {"paths": [{"value": value, "enabled": True, "timestampMethod": "receiveTime", "label": label}
                      for value, label in paths],
            "showXAxisLabels": True, "showYAxisLabels": True, "showLegend": True, "legendDisplay": "top",
            "showPlotValuesInLegend": False, "isSynced": True, "xAxisVal": "timestamp", "sidebarDimension": 240,
            "foxglovePanelTitle": f"{title} [{y_label}]", "lichtblickPanelTitle": f"{title} [{y_label}]"}


def _split(first: str, second, direction: str, percent: float = 50.0) -> dict:
    return {"first": first, "second": second, "direction": direction, "splitPercentage": percent}


def layout(rings: list[int], film_fields: tuple[str, ...] = ("h_min",), grid_topic: str | None = "/liner/grid",
           grid_range: tuple[float, float] = (0.0, 20e-6)) -> dict:
    """A Foxglove/Lichtblick layout (their "import layout" JSON) for a recording.

    Parameters
    ----------
    rings : list of int
        The ring numbers (``/ringpack/ring<k>`` topics).
    film_fields : tuple of str
        The ring fields plotted as the film (``h_gap`` and/or ``h_min``).
    grid_topic : str or None
        The ``foxglove.Grid`` topic of the liner film, shown in a 3D panel.
    grid_range : (float, float)
        Colour-map range of the liner film. [m]
    """
    ring = [(f"/ringpack/ring{k}.{field}", f"ring {k}" + (f" {field}" if len(film_fields) > 1 else ""))
            for k in rings for field in film_fields]
    panels = {
        "Plot!films": _plot(f"Film under each ring ({', '.join(film_fields)})", ring, "m"),
        "Plot!friction": _plot("Friction force", [("/ringpack/pack.F_fric", "pack")]
                               + [(f"/ringpack/ring{k}.F_fric", f"ring {k}") for k in rings], "N"),
        "Plot!oil": _plot("Oil in the pack and leaving it",
                          [(f"/ringpack/pack.{name}", label) for name, label in (
                              ("V_liner", "on the liner"), ("V_acc_total", "in front of the rings"),
                              ("V_under_rings", "under the rings"), ("V_consumed", "consumed"),
                              ("V_drained", "drained"), ("V_injected", "injected"))], "m3"),
        "Plot!consumption": _plot("Cylinder-oil consumption and feed, per cycle",
                                  [("/cycle.consumption", "consumption"), ("/cycle.feed_rate", "feed")], "g/kWh"),
        "RawMessages!cycle": {"topicPath": "/cycle", "diffEnabled": False, "diffMethod": "custom",
                              "diffTopicPath": "", "showFullMessageForDiff": False},
        "RosOut!log": {"searchTerms": [], "minLogLevel": 1},
    }
    right = _split("RawMessages!cycle", "RosOut!log", "column", 60)
    if grid_topic is not None:
        panels["3D!liner"] = {
            "followTf": "liner", "followMode": "follow-pose",
            "cameraState": {"perspective": False, "distance": 3.0, "phi": 0.0, "thetaOffset": 0.0,
                            "target": [0.0, -1.2, 0.0], "targetOffset": [0.0, 0.0, 0.0],
                            "targetOrientation": [0.0, 0.0, 0.0, 1.0], "fovy": 45.0, "near": 0.01, "far": 100.0},
            "scene": {"enableStats": False}, "transforms": {}, "layers": {}, "publish": {}, "imageMode": {},
            "topics": {grid_topic: {"visible": True, "colorMode": "colormap", "colorMap": "turbo",
                                    "colorField": "h", "minValue": grid_range[0], "maxValue": grid_range[1],
                                    "explicitAlpha": 1.0, "frameLocked": True}},
            "foxglovePanelTitle": "Liner oil film (top = TDC, colour = film [m])",
            "lichtblickPanelTitle": "Liner oil film (top = TDC, colour = film [m])",
        }
        right = _split("3D!liner", right, "column", 55)
    plots = _split(_split("Plot!films", "Plot!friction", "column"),
                   _split("Plot!oil", "Plot!consumption", "column"), "column")
    return {"configById": panels, "globalVariables": {}, "userNodes": {}, "playbackConfig": {"speed": 1.0},
            "layout": _split(plots, right, "row", 62)}
