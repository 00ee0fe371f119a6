"""Readers of the tables of a scenario file (see :mod:`twin.scenario`).

Each ``parse_*`` reads one table through :class:`twin.tomlkeys.Table`, so every
error names the file and the dotted key and unknown keys are rejected.
"""
from __future__ import annotations

import math
import re
from pathlib import Path

from .scenario import (ALGORITHMS, COMPRESSIONS, LOAD_SOURCE, LOG_TIMES, MAX_CYCLES, MAX_DURATION_S, ChannelSpec,
                       Connection, FmuSpec, GridSpec, RecordSpec, RunSpec, SummarySpec, VarRef)
from .tomlkeys import Table

__all__ = ["parse_fmus", "parse_run", "parse_connections", "parse_channels", "parse_record", "parse_summary"]

_INSTANCE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


def _varref(table: Table, key: str, text: str, instances: set[str]) -> VarRef:
    instance, dot, variable = text.partition(".")
    if not dot or not variable:
        raise table.error(key, f"must be 'Instance.variable', got {text!r}")
    if instance not in instances:
        raise table.error(key, f"unknown FMU instance {instance!r} in {text!r} "
                               f"(instances: {', '.join(sorted(instances))})")
    return VarRef(instance, variable)


def _path(table: Table, key: str, default=None) -> str:
    """A file path string (no NUL character, which no file system takes)."""
    text = table.str(key) if default is None else table.str(key, default)
    if "\0" in text:
        raise table.error(key, f"must be a file path, got {text[:80]!r}")
    return text


def _seconds_to_ns(table: Table, key: str, seconds: float) -> int:
    if not seconds * 1e9 < 2 ** 63:
        raise table.error(key, f"must be below {2 ** 63 / 1e9:.4g} s (int64 nanoseconds), got {seconds:g} s")
    ns = round(seconds * 1e9)
    if seconds > 0 and ns <= 0:
        raise table.error(key, f"must be at least 1 ns, got {seconds:g} s")
    return ns


def parse_fmus(root: Table, base: Path) -> tuple[FmuSpec, ...]:
    fmu_table = root.table("fmu")
    specs = []
    for name in fmu_table.data:
        if not _INSTANCE.match(name) or name == LOAD_SOURCE:
            raise fmu_table.error(name, "instance names are identifiers (letters, digits, _) "
                                        f"other than {LOAD_SOURCE!r}")
        entry = fmu_table.table(name)
        path = (base / _path(entry, "file")).resolve()
        params, paths = [], []
        if entry.has("parameters"):
            ptable = entry.table("parameters")
            for pname, value in ptable.data.items():
                ptable.raw(pname)
                if isinstance(value, dict):
                    sub = ptable.table(pname)
                    given = _path(sub, "path")
                    if not given.strip():
                        raise sub.error("path", "must name a file, got an empty string")
                    value = str((base / given).resolve())
                    paths.append(pname)
                    sub.finish()
                elif isinstance(value, float) and not math.isfinite(value):
                    raise ptable.error(pname, f"must be finite, got {value!r}")
                elif not isinstance(value, (bool, int, float, str)):
                    raise ptable.error(pname, f"must be a number, boolean, string or "
                                              f"{{ path = ... }}, got {value!r}")
                params.append((pname, value))
        entry.finish()
        specs.append(FmuSpec(name=name, path=path, parameters=tuple(params), key=entry.path,
                             path_parameters=tuple(paths)))
    if not specs:
        raise root.error("fmu", "must name at least one FMU ([fmu.<Instance>] with file = ...)")
    return tuple(specs)


def parse_run(root: Table, instances: set[str]) -> RunSpec:
    run = root.table("run")
    has_deg, has_s = run.has("step_deg"), run.has("step_s")
    if has_deg == has_s:
        raise run.error("step_deg", "give exactly one of step_deg (crank angle [deg]) or step_s [s]")
    step_angle = math.radians(run.float("step_deg", exclusive_minimum=True, minimum=0.0,
                                        maximum=90.0)) if has_deg else None
    step_ns = _seconds_to_ns(run, "step_s", run.float("step_s", minimum=0.0, exclusive_minimum=True,
                                                      maximum=10.0)) if has_s else None
    has_cycles, has_duration = run.has("cycles"), run.has("duration_s")
    if has_cycles == has_duration:
        raise run.error("cycles", "give exactly one of cycles (engine revolutions) or duration_s [s]")
    cycles = run.float("cycles", minimum=0.0, exclusive_minimum=True, maximum=MAX_CYCLES) if has_cycles else None
    duration_ns = (_seconds_to_ns(run, "duration_s", run.float("duration_s", minimum=0.0,
                                                               exclusive_minimum=True, maximum=MAX_DURATION_S))
                   if has_duration else None)
    start_ns = _seconds_to_ns(run, "start_s", run.float("start_s", 0.0, minimum=0.0))
    algorithm = run.str("algorithm", "gauss-seidel", choices=ALGORITHMS)
    order = run.str_list("order", tuple(sorted(instances)))
    if sorted(order) != sorted(instances):
        raise run.error("order", f"must list every FMU instance exactly once "
                                 f"({', '.join(sorted(instances))}), got {list(order)}")
    crank_angle = _varref(run, "crank_angle", run.str("crank_angle", "Engine.crank_angle"), instances)
    crank_speed = _varref(run, "crank_speed", run.str("crank_speed", "Engine.crank_speed"), instances)
    pipeline = run.bool("pipeline", True)
    run.finish()
    return RunSpec(start_ns=start_ns, step_ns=step_ns, step_angle=step_angle, cycles=cycles,
                   duration_ns=duration_ns, algorithm=algorithm, order=order,
                   crank_angle=crank_angle, crank_speed=crank_speed, pipeline=pipeline)


def parse_connections(root: Table, instances: set[str]) -> tuple[Connection, ...]:
    connections = []
    seen: dict[VarRef, str] = {}
    for entry in root.tables("connection", required=True):
        source_text = entry.str("from")
        source = None if source_text == LOAD_SOURCE else _varref(entry, "from", source_text, instances)
        for target_text in entry.str_list("to"):
            target = _varref(entry, "to", target_text, instances)
            if target in seen:
                raise entry.error("to", f"input {target} is already connected at {seen[target]}")
            seen[target] = entry.key("to")
            connections.append(Connection(source=source, target=target, key=entry.key("to")))
        entry.finish()
    return tuple(connections)


def parse_channels(root: Table, instances: set[str]) -> tuple[ChannelSpec, ...]:
    channels = []
    topics: set[str] = set()
    for entry in root.tables("channel", required=True):
        topic = entry.str("topic")
        if not topic.startswith("/") or topic in topics:
            raise entry.error("topic", f"must start with '/' and be unique, got {topic!r}")
        topics.add(topic)
        instance = entry.str("fmu")
        if instance not in instances:
            raise entry.error("fmu", f"unknown FMU instance {instance!r} "
                                     f"(instances: {', '.join(sorted(instances))})")
        variables = entry.str_list("variables", ())
        optional = entry.str_list("optional", ())
        arrays: tuple[tuple[str, str], ...] = ()
        if entry.has("arrays"):
            atable = entry.table("arrays")
            arrays = tuple((field, atable.str(field)) for field in list(atable.data))
            for field, template in arrays:
                if template.count("[*]") != 1:
                    raise atable.error(field, f"must contain one '[*]', got {template!r}")
            atable.finish()
        if not variables and not arrays:
            raise entry.error("variables", "a channel needs variables or arrays")
        per_ring = "{k}" in topic
        for name in variables + optional + tuple(t for _, t in arrays):
            if ("{k}" in name) != per_ring:
                raise entry.error("variables", f"'{{k}}' must appear in the topic and in every "
                                               f"variable or in neither, got {name!r} on {topic!r}")
        every = entry.int("every", 1, minimum=1)
        grid = _parse_grid(entry, dict(arrays), topics) if entry.has("grid") else None
        entry.finish()
        channels.append(ChannelSpec(topic=topic, instance=instance, variables=variables,
                                    arrays=arrays, every=every, key=entry.path, optional=optional, grid=grid))
    return tuple(channels)


def _parse_grid(entry: Table, arrays: dict[str, str], topics: set[str]) -> GridSpec:
    """``grid = { topic = "/liner/grid", field = "h", positions = "y" }`` of a channel with arrays."""
    table = entry.table("grid")
    topic = table.str("topic")
    if not topic.startswith("/") or topic in topics:
        raise table.error("topic", f"must start with '/' and be unique, got {topic!r}")
    topics.add(topic)
    names = {}
    for key in ("field", "positions"):
        names[key] = table.str(key)
        if names[key] not in arrays:
            raise table.error(key, f"must name one of the channel's arrays ({', '.join(arrays) or 'none'}), "
                                   f"got {names[key]!r}")
    frame_id = table.str("frame_id", "liner")
    table.finish()
    return GridSpec(topic=topic, field=names["field"], positions=names["positions"], frame_id=frame_id,
                    key=table.path)


def parse_record(root: Table, name: str) -> RecordSpec:
    record = root.table("record", {}) if root.has("record") else Table({}, root.file, "record")
    path = Path(_path(record, "file", f"runs/{name}.mcap").replace("{name}", name))
    chunk_kib = record.int("chunk_kib", 1024, minimum=1, maximum=1 << 16)   # 64 MiB: what replay reads
    compression = record.str("compression", "zstd", choices=COMPRESSIONS)
    flush_each_cycle = record.bool("flush_each_cycle", True)
    log_time = record.str("log_time", "simulation", choices=LOG_TIMES)
    record.finish()
    return RecordSpec(path=path, chunk_bytes=chunk_kib * 1024, compression=compression,
                      flush_each_cycle=flush_each_cycle, log_time=log_time)


def parse_summary(root: Table, instances: set[str]) -> SummarySpec:
    table = root.table("summary")
    roles = {}
    for role, default in (("engine", "Engine"), ("lubricator", "Lubricator"), ("ringpack", "RingPack")):
        roles[role] = table.str(role, default)
        if roles[role] not in instances:
            raise table.error(role, f"unknown FMU instance {roles[role]!r}")
    density = table.float("oil_density_kg_m3", None, minimum=100.0, maximum=3000.0)
    density_from = None
    if table.has("oil_density_from"):
        density_from = _varref(table, "oil_density_from", table.str("oil_density_from"), instances)
    if (density is None) == (density_from is None):
        raise table.error("oil_density_kg_m3", "give exactly one of oil_density_kg_m3 [kg/m3] or "
                                               "oil_density_from = 'Instance.parameter'")
    table.finish()
    return SummarySpec(oil_density=density, oil_density_from=density_from, **roles)
