"""Replay of a recorded run: summary text, CSV export, crank-angle axis.

The crank angle at which the ring pack's outputs hold follows from the
coupling contract (the RingPack's inputs hold over a step, its crank angle
input is the angle at the start of the step, and it advances by
``crank_speed * h``): a RingPack sample at ``t_n+1`` belongs to
``theta_in + omega_in h``, where ``(theta_in, omega_in)`` are the Engine's
outputs at ``t_n`` under Jacobi coupling and at ``t_n+1`` under Gauss-Seidel
(there the ring pack runs one step ahead, see :mod:`twin.master`).
"""
from __future__ import annotations

import csv
import json
import math
import re
from pathlib import Path

import numpy as np

from .files import atomic_output
from .mcapio import RunFile
from .table import cycle_table, format_table

__all__ = ["summary_text", "export_csv", "ringpack_crank_angle", "cycle_rows", "film_field", "write_layout",
           "ring_topics"]


def ring_topics(run: RunFile) -> list[tuple[int, str]]:
    """``[(k, "/ringpack/ring<k>")]`` of the rings in ``run``, in ring order."""
    rings = []
    for topic in run.topics():
        if topic.startswith("/ringpack/ring") and topic[len("/ringpack/ring"):].isdigit():
            rings.append((int(topic[len("/ringpack/ring"):]), topic))
    return sorted(rings)


def film_field(run: RunFile, topic: str) -> str:
    """The film a ring channel shows best: ``h_gap`` (expected gap, > 0) if recorded, else ``h_min``."""
    return "h_gap" if "h_gap" in run.fields(topic) else "h_min"


def write_layout(run: RunFile, path: str | Path | None = None) -> Path:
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


def cycle_rows(run: RunFile) -> list[dict]:
    """The ``/cycle`` messages of ``run``."""
    if "/cycle" not in run.topics():
        return []
    return run.topic("/cycle")[1]


def _totals(rows: list[dict]) -> list[tuple[str, str]]:
    whole = [r for r in rows if r.get("complete")]
    if not rows:
        return []
    out = []
    for label, subset in (("all cycles", rows), ("whole cycles", whole)):
        if not subset:
            continue
        e = sum(r["E_shaft"] for r in subset)
        mass = sum(r["consumption"] * r["E_shaft"] for r in subset if math.isfinite(r["consumption"]))
        fed = sum(r["feed_rate"] * r["E_shaft"] for r in subset if math.isfinite(r["feed_rate"]))
        out.append((label, f"{len(subset)} cycles, friction {sum(r['E_fric'] for r in subset):.1f} J, "
                           f"injected {sum(r['V_injected'] for r in subset) * 1e9:.2f} mm3, consumed "
                           f"{sum(r['V_consumed'] for r in subset) * 1e9:.3f} mm3, drained "
                           f"{sum(r['V_drained'] for r in subset) * 1e9:.3f} mm3, consumption "
                           f"{mass / e if e > 0 else math.nan:.4f} g/kWh, feed {fed / e if e > 0 else math.nan:.3f} g/kWh"))
    return out


def summary_text(run: RunFile) -> str:
    """What a recorded run was and what came out of it, as text."""
    scen = run.metadata.get("scenario", {})
    outcome = run.metadata.get("outcome", {})
    lines = [f"file        {run.path}  ({run.path.stat().st_size / 1024:.0f} KiB)"]
    if not run.complete:
        lines.append(f"state       TRUNCATED: {run.note}  (use `twin replay --recover OUT.mcap`)")
    elif "recovery" in run.metadata:
        lines.append(f"state       recovered from {run.metadata['recovery'].get('source', '?')}")
    lines.append(f"scenario    {scen.get('name', '?')}  ({scen.get('file', '?')})")
    step_ns = int(scen.get("step_ns", "0") or 0)
    lines.append(f"master      {scen.get('algorithm', '?')}, order {', '.join(json.loads(scen.get('order', '[]')))}, "
                 f"step {step_ns * 1e-6:.4f} ms")
    if outcome:
        lines.append(f"outcome     {outcome.get('status')}" + (f": {outcome['message']}" if outcome.get("message") else ""))
    else:
        lines.append("outcome     unknown (the run did not finish its file)")
    last = max((m.log_time for m in run.messages), default=run.offset_ns) - run.offset_ns
    lines.append(f"simulated   {last * 1e-9:.4f} s, {len(run.messages)} messages")
    recording = run.metadata.get("recording", {})
    if recording:
        lines.append(f"recorded    {recording.get('wall_clock_start', '?')} (wall clock at the start); log time = "
                     f"{'wall clock' if run.offset_ns else 'simulation time'}")
    lines.append("")
    counts = run.counts()
    lines.append(format_table(["topic", "messages", "schema"],
                              [[c.topic, counts[c.topic], run.schemas[c.schema_id].name if c.schema_id in run.schemas
                                else "-"] for c in run.channels.values()]))
    rows = cycle_rows(run)
    if rows:
        lines += ["", cycle_table(rows)]
        lines += [""] + [f"{label:<13} {text}" for label, text in _totals(rows)]
    return "\n".join(lines)


def _file_name(topic: str) -> str:
    """A file name for a topic: ``/ringpack/ring1`` -> ``ringpack_ring1`` (a recording's topics are
    untrusted: anything but letters, digits, ``_ . -`` becomes ``_``, at most 100 characters)."""
    name = re.sub(r"[^A-Za-z0-9_.-]", "_", topic.strip("/"))[:100]
    return name if name.strip(".") else "topic"


def export_csv(run: RunFile, directory: str | Path) -> list[Path]:
    """One CSV per topic (``engine.csv``, ``ringpack_ring1.csv``, ...): time [s] and every field.

    Array fields become one column per element (``h[1]``, ``h[2]``, ...).
    """
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    written = []
    for topic in dict.fromkeys(run.topics()):
        if topic == "/log" or run.schema_name(topic) == "foxglove.Grid":   # the grid is /liner/film's array again
            continue
        times, msgs = run.topic(topic)
        if not msgs:
            continue
        fields = [f for f in (run.fields(topic) or list(msgs[0])) if f in msgs[0]]
        header, cols = ["time_s"], []
        for f in fields:
            if isinstance(msgs[0][f], list):
                header += [f"{f}[{j}]" for j in range(1, len(msgs[0][f]) + 1)]
            else:
                header.append(f)
            cols.append(f)
        path = directory / (_file_name(topic) + ".csv")
        with atomic_output(path) as part, open(part, "w", newline="") as fh:
            out = csv.writer(fh)
            out.writerow(header)
            for t, m in zip(times, msgs):
                row = [repr(int(t) * 1e-9)]
                for f in cols:
                    v = m[f]
                    row += [repr(x) for x in v] if isinstance(v, list) else [repr(v)]
                out.writerow(row)
        written.append(path)
    return written


def ringpack_crank_angle(run: RunFile, times: np.ndarray, engine_topic: str = "/engine") -> np.ndarray:
    """Crank angle [rad, continuous] at which ring-pack samples logged at ``times`` [ns] hold.

    See the module docstring. Samples before the first step (log time 0) get
    the Engine's initial angle; times missing from the engine channel get NaN.
    """
    t_eng, msgs = run.topic(engine_topic)
    theta = np.array([m["crank_angle"] for m in msgs], dtype=float)
    omega = np.array([m["crank_speed"] for m in msgs], dtype=float)
    scen = run.metadata.get("scenario", {})
    step_ns = int(scen.get("step_ns", "0") or 0)
    h = step_ns * 1e-9
    jacobi = scen.get("algorithm") == "jacobi"
    index = {int(t): i for i, t in enumerate(t_eng)}
    out = np.full(len(times), np.nan)
    for j, t in enumerate(times):
        i = index.get(int(t))
        if int(t) == int(t_eng[0]) and i is not None:
            out[j] = theta[i]
            continue
        if jacobi:
            i = index.get(int(t) - step_ns)
        if i is not None:
            out[j] = theta[i] + omega[i] * h
    return out
