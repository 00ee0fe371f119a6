"""Plain-text tables for the terminal (run and replay summaries).

The per-cycle table shows the whole cycles; a partial cycle (a run that does
not start or end at TDC) is named in a line under it and counted in the
"all cycles" totals, not shown as if it were a cycle. A legend says what each
oil column counts.
"""
from __future__ import annotations

import math
import textwrap
from typing import Iterable, Sequence

__all__ = ["format_table", "cycle_table", "CYCLE_COLUMNS", "OIL_LEGEND", "FILM_SHOWN_FROM"]

#: (header, row key, scale to the shown unit, format)
CYCLE_COLUMNS = (
    ("cycle", "cycle", 1.0, "{:.0f}"),
    ("load [%]", "load_mean", 100.0, "{:.1f}"),
    ("speed [rpm]", "speed_mean_rpm", 1.0, "{:.2f}"),
    ("E_fric [J]", "E_fric", 1.0, "{:.1f}"),
    ("P_fric [kW]", "P_fric_mean", 1e-3, "{:.3f}"),
    ("film [um]", "film_min", 1e6, "film"),
    ("ring", "film_ring", 1.0, "{:.0f}"),
    ("asperity [%]", "asperity_share", 100.0, "{:.2f}"),
    ("injected [mm3]", "V_injected", 1e9, "{:.2f}"),
    ("consumed [mm3]", "V_consumed", 1e9, "{:.3f}"),
    ("evaporated [mm3]", "V_evaporated", 1e9, "{:.3f}"),
    ("drained [mm3]", "V_drained", 1e9, "{:.3f}"),
    ("retained [mm3]", "V_retained", 1e9, "{:.3f}"),
    ("on liner [mm3]", "V_liner", 1e9, "{:.1f}"),
    ("in banks [mm3]", "V_banks", 1e9, "{:.2f}"),
    ("in films [mm3]", "V_films", 1e9, "{:.2f}"),
    ("consumption [g/kWh]", "consumption", 1.0, "{:.4f}"),
    ("evaporation [g/kWh]", "evaporation", 1.0, "{:.4f}"),
    ("drain [g/kWh]", "drain_rate", 1.0, "{:.4f}"),
    ("retained [g/kWh]", "retained", 1.0, "{:.4f}"),
    ("feed [g/kWh]", "feed_rate", 1.0, "{:.3f}"),
)

#: What the oil columns count (printed under the table).
OIL_LEGEND = ("oil per cycle: injected by the lubricator; consumed = past the top ring into the combustion "
              "chamber (what 'consumption' counts, per shaft work: the top ring's throw-off); evaporated = from the liner film "
              "above the top ring into the cylinder gas ('evaporation' per shaft work; 0 unless the ring pack's "
              "evaporation is on, '-' from a ring pack without it); drained = scraped past the bottom ring to the "
              "scavenge space ('drain' per shaft work); retained = the change over the cycle of the oil still in "
              "the model ('retained' per shaft work; negative when the model gives up oil), so that injected = "
              "consumed + evaporated + drained + retained. Still in the model at the cycle's end: on the liner, "
              "in the banks in front of the rings, in the films under them.")


def format_table(headers: Sequence[str], rows: Iterable[Sequence[str]]) -> str:
    """Right-aligned columns separated by two spaces, with a rule under the header."""
    rows = [list(map(str, r)) for r in rows]
    widths = [max([len(h)] + [len(r[i]) for r in rows]) for i, h in enumerate(headers)]
    line = "  ".join(h.rjust(w) for h, w in zip(headers, widths))
    out = [line, "  ".join("-" * w for w in widths)]
    out += ["  ".join(c.rjust(w) for c, w in zip(r, widths)) for r in rows]
    return "\n".join(out)


#: Films below this are not a physical film (a floor value, contact): shown as "<0.01". [m]
FILM_SHOWN_FROM = 1e-8


def _cell(value, scale, fmt) -> str:
    if isinstance(value, bool):
        return "yes" if value else "no"
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    if fmt == "film":
        return f"<{FILM_SHOWN_FROM * scale:g}" if value < FILM_SHOWN_FROM else f"{value * scale:.3g}"
    return fmt.format(value * scale if scale is not None else value)


def _partial_note(row: dict) -> str:
    span = row.get("t_end", math.nan) - row.get("t_start", math.nan)
    return f"cycle {row.get('cycle', math.nan):.0f} ({span:.4g} s, {row.get('E_fric', math.nan):.3g} J)"


def cycle_table(rows: Iterable[dict]) -> str:
    """The per-cycle summary (rows of :class:`twin.cycles.CycleObserver`) as text: whole cycles, then a line
    naming the partial ones and the legend (see the module docstring)."""
    rows = list(rows)
    whole = [r for r in rows if r.get("complete")]
    partial = [r for r in rows if not r.get("complete")]
    shown = whole or rows
    body = [[_cell(r.get(key), scale, fmt) for _, key, scale, fmt in CYCLE_COLUMNS] for r in shown]
    if not whole:
        for cells in body:
            cells[0] += " (partial)"
    out = [format_table([c[0] for c in CYCLE_COLUMNS], body)]
    if whole and partial:
        out.append(f"partial cycles, not in the table (in the 'all cycles' totals): "
                   f"{', '.join(_partial_note(r) for r in partial)}")
    out.append(textwrap.fill(OIL_LEGEND, width=120))
    return "\n".join(out)
