"""Replay of a recorded run: summary text, CSV export, plots, Foxglove layout, in one pass over the file.

``twin replay`` reads the file once (:func:`twin.replaypass.replay_pass`),
never holding more than one chunk and the per-cycle aggregates, so its memory
does not grow with the recording's length (docs/recording.md states it in
bytes).

The crank angle at which the ring pack's outputs hold follows from the
coupling contract (the RingPack's inputs hold over a step, its crank angle
input is the angle at the start of the step, and it advances by
``crank_speed * h``): a RingPack sample at ``t_n+1`` belongs to
``theta_in + omega_in h``, where ``(theta_in, omega_in)`` are the Engine's
outputs at ``t_n`` under Jacobi coupling and at ``t_n+1`` under Gauss-Seidel
(there the ring pack runs one step ahead, see :mod:`twin.master`);
:class:`twin.aggregates.CrankClock` applies it.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import RecordingError
from .files import atomic_output
from .mcapio import ReadLimits, RunFile, RunIndex
from .table import cycle_table, format_table

__all__ = ["summary_text", "export_csv", "ringpack_crank_angle", "film_field", "write_layout", "ring_topics",
           "replay_file", "ReplayResult"]


def ring_topics(run: RunIndex) -> list[tuple[int, str]]:
    """``[(k, "/ringpack/ring<k>")]`` of the rings in ``run``, in ring order."""
    rings = []
    for topic in run.topics():
        if topic.startswith("/ringpack/ring") and topic[len("/ringpack/ring"):].isdigit():
            rings.append((int(topic[len("/ringpack/ring"):]), topic))
    return sorted(rings)


def film_field(run: RunIndex, topic: str) -> str:
    """The film a ring channel shows best: ``h_gap`` (expected gap, > 0) if recorded, else ``h_min``."""
    return "h_gap" if "h_gap" in run.fields(topic) else "h_min"


def write_layout(run: RunIndex, path: str | Path | None = None) -> Path:
    """Write the Foxglove layout of ``run`` (:func:`twin.foxglove.layout`) to ``path``.

    Default: next to the recording, ``<name>.foxglove-layout.json``.
    """
    from .foxglove import layout

    rings = ring_topics(run)
    films = (film_field(run, rings[0][1]),) if rings else ("h_min",)
    grid = next((t for t in run.topics() if run.schema_name(t) == "foxglove.Grid"), None)
    out = Path(path) if path is not None else run.path.with_suffix(".foxglove-layout.json")
    with atomic_output(out) as part:
        part.write_text(json.dumps(layout([k for k, _ in rings], films, grid), indent=1) + "\n", encoding="utf-8")
    return out


def _sum(rows: list[dict], key: str) -> float:
    return sum(r.get(key, math.nan) for r in rows)


def _evaporated(rows: list[dict]) -> float:
    """The oil evaporated over ``rows`` [m³]: 0 where a row has none (a ring pack without V_evaporated)."""
    return sum(v for v in (r.get("V_evaporated", math.nan) for r in rows) if math.isfinite(v))


def _totals(rows: list[dict]) -> list[tuple[str, str]]:
    whole = [r for r in rows if r.get("complete")]
    out = []
    for label, subset in (("all cycles", rows), ("whole cycles", whole)):
        if not subset:
            continue
        e = _sum(subset, "E_shaft")
        mass = sum(r["consumption"] * r["E_shaft"] for r in subset if math.isfinite(r.get("consumption", math.nan)))
        fed = sum(r["feed_rate"] * r["E_shaft"] for r in subset if math.isfinite(r.get("feed_rate", math.nan)))
        out.append((label, f"{len(subset)} cycles, friction {_sum(subset, 'E_fric'):.1f} J, "
                           f"injected {_sum(subset, 'V_injected') * 1e9:.2f} mm3, consumed "
                           f"{_sum(subset, 'V_consumed') * 1e9:.3f} mm3, evaporated "
                           f"{_evaporated(subset) * 1e9:.3f} mm3, drained "
                           f"{_sum(subset, 'V_drained') * 1e9:.3f} mm3, consumption "
                           f"{mass / e if e > 0 else math.nan:.4f} g/kWh, feed {fed / e if e > 0 else math.nan:.3f} g/kWh"))
    return out


def oil_balance_text(rows: list[dict]) -> str:
    """Where the oil went over the run: at the start + injected = consumed + evaporated + drained + still in the
    model."""
    if not rows or "V_liner" not in rows[-1]:
        return ""
    start = rows[0].get("V_model_start", math.nan)
    injected, consumed, drained = (_sum(rows, k) for k in ("V_injected", "V_consumed", "V_drained"))
    last = rows[-1]
    held = last["V_liner"] + last["V_banks"] + last["V_films"]
    evaporated = _evaporated(rows)
    gap = start + injected - consumed - evaporated - drained - held
    mm3 = 1e9
    return (f"oil balance  in the model at the start {start * mm3:.1f} + injected {injected * mm3:.1f} = "
            f"consumed {consumed * mm3:.1f} + evaporated {evaporated * mm3:.1f} + drained {drained * mm3:.1f} + "
            f"still in the model {held * mm3:.1f} "
            f"(on the liner {last['V_liner'] * mm3:.1f}, in banks {last['V_banks'] * mm3:.2f}, in films "
            f"{last['V_films'] * mm3:.2f}) mm3; unaccounted {gap * mm3:.3g} mm3 (any supply other than the "
            "injection, and rounding)")


def summary_text(run: RunIndex, rows: list[dict]) -> str:
    """What a recorded run was and what came out of it, as text (``rows``: its ``/cycle`` messages)."""
    scen = run.metadata.get("scenario", {})
    outcome = run.metadata.get("outcome", {})
    lines = [f"file        {run.path}  ({run.file_size / 1024:.0f} KiB)"]
    if not run.complete:
        lines.append(f"state       TRUNCATED: {run.note}  (use `twin replay --recover OUT.mcap`)")
    elif "recovery" in run.metadata:
        lines.append(f"state       recovered from {run.metadata['recovery'].get('source', '?')}")
    lines.append(f"scenario    {scen.get('name', '?')}  ({scen.get('file', '?')})")
    step_ns = int(scen.get("step_ns", "0") or 0)
    order = json.loads(scen.get("order", "[]") or "[]")
    lines.append(f"master      {scen.get('algorithm', '?')}, order {', '.join(map(str, order))}, "
                 f"step {step_ns * 1e-6:.4f} ms")
    if outcome:
        lines.append(f"outcome     {outcome.get('status')}" + (f": {outcome['message']}" if outcome.get("message") else ""))
    else:
        lines.append("outcome     unknown (the run did not finish its file)")
    last = (run.last_log_time if run.last_log_time is not None else run.offset_ns) - run.offset_ns
    lines.append(f"simulated   {last * 1e-9:.4f} s, {run.n_messages} messages")
    recording = run.metadata.get("recording", {})
    if recording:
        lines.append(f"recorded    {recording.get('wall_clock_start', '?')} (wall clock at the start); log time = "
                     f"{'wall clock' if run.offset_ns else 'simulation time'}")
    lines.append("")
    counts = run.counts()
    lines.append(format_table(["topic", "messages", "schema"],
                              [[c.topic, counts[c.topic], run.schemas[c.schema_id].name if c.schema_id in run.schemas
                                else "-"] for c in run.channels.values()]))
    if rows:
        lines += ["", cycle_table(rows)]
        lines += [""] + [f"{label:<13} {text}" for label, text in _totals(rows)]
        balance = oil_balance_text(rows)
        if balance:
            lines.append(balance)
    return "\n".join(lines)


def export_csv(path: str | Path, directory: str | Path, limits: ReadLimits = ReadLimits()) -> list[Path]:
    """One CSV per topic of the recording ``path`` in ``directory`` (:class:`twin.replaypass.CsvExport`)."""
    from .replaypass import CsvExport, replay_pass

    index = RunIndex(path=Path(path))
    export = CsvExport(directory, index)
    replay_pass(path, [export], limits, index=index)
    return export.written


def ringpack_crank_angle(run: RunFile, times: np.ndarray, engine_topic: str = "/engine") -> np.ndarray:
    """Crank angle [rad, continuous] at which ring-pack samples logged at ``times`` [ns] hold, for a run read
    whole (the replay pass applies the same :class:`twin.aggregates.CrankClock` as it reads)."""
    from .aggregates import CrankClock

    scen = run.metadata.get("scenario", {})
    t_eng, msgs = run.topic(engine_topic)
    clock = CrankClock(int(scen.get("step_ns", "0") or 0), scen.get("algorithm") == "jacobi", keep=len(msgs) + 1)
    for t, m in zip(t_eng, msgs):
        clock.engine(int(t), m["crank_angle"], m["crank_speed"])
    return np.array([clock.angle(int(t)) for t in times])


@dataclass(frozen=True)
class ReplayResult:
    """What :func:`replay_file` wrote (None: not asked for)."""

    index: RunIndex
    summary: str
    csv: list[Path] | None = None
    plots: list[Path] | None = None
    layout: Path | None = None
    recovered: int | None = None


def replay_file(file: str | Path, plot: Path | None = None, csv: Path | None = None, recover_to: Path | None = None,
                layout: bool = False, progress: bool = False, limits: ReadLimits = ReadLimits()) -> ReplayResult:
    """``twin replay``: (recover ``file`` into ``recover_to`` and replay that,) one pass for the summary, CSV
    files and plot aggregates; then the plots and the layout.

    Raises
    ------
    RecordingError
        Not a readable MCAP file, or no message readable in it (a file cut after its first bytes, or
        stopped at a limit before its first message).
    """
    from .mcapio import recover
    from .plotdata import PlotData
    from .replaypass import CsvExport, CycleRows, progress_bar, replay_pass

    source, recovered = Path(file), None
    if recover_to is not None:
        bar, on_progress = progress_bar("recover", progress)
        try:
            recovered = recover(source, recover_to, limits, on_progress=on_progress).n_messages
        finally:
            bar.close()
        source = Path(recover_to)
    index = RunIndex(path=source)
    rows = CycleRows()
    export = CsvExport(csv, index) if csv is not None else None
    data = PlotData(index) if plot is not None else None
    replay_pass(source, [c for c in (rows, export, data) if c is not None], limits, progress, index)
    if index.n_messages == 0:
        raise RecordingError(f"{source}: no message could be read ({index.note or 'the file holds none'}); "
                             "not the recording of a run")
    plots = None
    if data is not None:
        from .plots import make_plots

        plots = make_plots(data, rows.rows, plot)
    return ReplayResult(index=index, summary=summary_text(index, rows.rows),
                        csv=export.written if export is not None else None, plots=plots,
                        layout=write_layout(index) if layout else None, recovered=recovered)
