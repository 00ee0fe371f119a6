"""A synthetic long recording written straight with the MCAP writer (fast: no master, no recorder).

The channels, metadata and ``/cycle`` rows are those of a twin recording, so
``twin replay`` reads it as one; the values are smooth made-up numbers of
plausible size (films of micrometres, oil volumes of mm3), a crank turning at
a constant speed. Used to show that replay's memory does not grow with the
recording's length.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

from mcap.writer import CompressionType, Writer

from twin.cycles import CYCLE_FIELDS
from twin.schemas import encode

OMEGA = 10.0      # rad/s


def _schema(writer: Writer, title: str, fields: list[str]) -> int:
    props = {f: {"type": "number"} for f in fields}
    return writer.register_schema(title, "jsonschema", json.dumps({"title": title, "type": "object",
                                                                     "properties": props}).encode())


def _channel(writer: Writer, topic: str, schema: int, fields: list[str], every: int = 1) -> int:
    return writer.register_channel(topic, "json", schema, {"every": str(every),
                                                          "variables": json.dumps({f: f for f in fields})})


def write_long_recording(path: Path, cycles: int, steps_per_cycle: int = 90, rings: int = 2,
                         liner: int = 460, liner_every: int = 5) -> Path:
    """Write ``cycles`` engine cycles of ``steps_per_cycle`` steps to ``path`` (zstd chunks of 1 MiB)."""
    step_ns = round(2 * math.pi / OMEGA / steps_per_cycle * 1e9)
    engine_f = ["crank_angle", "crank_speed", "load", "cycle", "shaft_power"]
    pack_f = ["F_fric", "E_fric", "V_liner", "V_acc_total", "V_under_rings", "V_consumed", "V_drained",
              "V_injected", "V_supplied", "budget_error"]
    ring_f = ["h_min", "h_gap", "F_fric", "P_fric"]
    y = [0.005 * j for j in range(liner)]
    with open(path, "wb") as fh:
        w = Writer(fh, compression=CompressionType.ZSTD, chunk_size=1 << 20)
        w.start(profile="", library="twinlong")
        eng = _channel(w, "/engine", _schema(w, "twin.engine", engine_f), engine_f)
        pack = _channel(w, "/ringpack/pack", _schema(w, "twin.ringpack.pack", pack_f), pack_f)
        ring_schema = _schema(w, "twin.ringpack.ring", ring_f)
        ring = [_channel(w, f"/ringpack/ring{k}", ring_schema, ring_f) for k in range(1, rings + 1)]
        film = _channel(w, "/liner/film", _schema(w, "twin.liner.film", ["y", "h"]), ["y", "h"], liner_every)
        names = [n for n, _, _ in CYCLE_FIELDS]
        cyc = _channel(w, "/cycle", _schema(w, "twin.cycle", names), names)
        w.add_metadata("scenario", {"name": "long", "file": "synthetic", "algorithm": "gauss-seidel",
                                    "order": json.dumps(["Engine", "Lubricator", "RingPack"]),
                                    "step_ns": str(step_ns)})
        w.add_metadata("recording", {"log_time_offset_ns": "0"})
        seq = {}

        def put(channel: int, t: int, message: dict) -> None:
            seq[channel] = seq.get(channel, 0) + 1
            w.add_message(channel, t, encode(message), t, seq[channel])

        for n in range(cycles * steps_per_cycle + 1):
            t = n * step_ns
            theta = OMEGA * t * 1e-9
            c = math.floor(theta / (2 * math.pi) + 1e-9)
            put(eng, t, {"crank_angle": theta, "crank_speed": OMEGA, "load": 0.75, "cycle": float(c),
                         "shaft_power": 1e6})
            s = math.sin(theta)
            held = (1e-6 * (1 + 0.1 * s), 2e-8 * (1 + s * s), 1e-8 * (2 + s))
            put(pack, t, {"F_fric": 500 * s, "E_fric": 100 * t * 1e-9, "V_liner": held[0], "V_acc_total": held[1],
                          "V_under_rings": held[2], "V_consumed": 4e-9 * t * 1e-9, "V_drained": 3e-9 * t * 1e-9,
                          "V_injected": 1e-7 * math.floor(t * 1e-9), "V_supplied": 0.0, "budget_error": 1e-12})
            for k, ch in enumerate(ring, start=1):
                put(ch, t, {"h_min": 1e-6 * (1.5 + s) * k, "h_gap": 1e-6 * (2 + s) * k, "F_fric": 100 * s,
                            "P_fric": abs(100 * s * OMEGA)})
            if n % liner_every == 0:
                put(film, t, {"y": y, "h": [1e-6 * (1 + 0.5 * math.sin(theta + 0.01 * j)) for j in range(liner)]})
            if n > 0 and n % steps_per_cycle == 0:
                row = {name: 0.0 for name in names}
                row.update(cycle=float(c - 1), complete=True, t_start=(t - steps_per_cycle * step_ns) * 1e-9,
                           t_end=t * 1e-9, load_mean=0.75, speed_mean_rpm=OMEGA * 30 / math.pi, E_fric=62.8,
                           E_shaft=6.28e5, V_injected=1e-7, V_consumed=2.5e-9, V_drained=1.9e-9,
                           V_liner=held[0], V_banks=held[1], V_films=held[2], V_model_start=sum(held),
                           consumption=0.013, feed_rate=0.5, film_min=1e-6, film_ring=1)
                put(cyc, t, row)
        w.add_metadata("outcome", {"status": "completed", "message": ""})
        w.finish()
    return path
