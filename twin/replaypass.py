"""One pass over a recording, message by message, for every output of ``twin replay``.

:func:`replay_pass` reads the file with :func:`twin.mcapio.scan` (one record
held at a time), decodes only the topics some consumer wants, and hands each
step's messages (those of one log time, ``/engine`` first) to every consumer:
``add(topic, t_ns, message)`` with ``t_ns`` the time since the run start;
``finish()`` at the end. Consumers here: :class:`CycleRows` (the ``/cycle``
rows for the summary), :class:`CsvExport` (one CSV per topic, written as the
messages come); the plots' :class:`twin.plotdata.PlotData`.
A progress bar (tqdm, on stderr) follows the bytes read.
"""
from __future__ import annotations

import csv
import re
from contextlib import ExitStack
from pathlib import Path

from .files import atomic_output
from .mcapio import ReadLimits, RunIndex, scan

__all__ = ["replay_pass", "progress_bar", "CycleRows", "CsvExport", "csv_file_name"]


class CycleRows:
    """The ``/cycle`` messages (one per engine cycle: small)."""

    topics = {"/cycle"}

    def __init__(self):
        self.rows: list[dict] = []

    def add(self, topic: str, t_ns: int, message: dict) -> None:
        self.rows.append(message)

    def finish(self) -> None:
        pass


def csv_file_name(topic: str) -> str:
    """A file name for a topic: ``/ringpack/ring1`` -> ``ringpack_ring1`` (a recording's topics are
    untrusted: anything but letters, digits, ``_ . -`` becomes ``_``, at most 100 characters)."""
    name = re.sub(r"[^A-Za-z0-9_.-]", "_", topic.strip("/"))[:100]
    return name if name.strip(".") else "topic"


class CsvExport:
    """One CSV per topic (``engine.csv``, ``ringpack_ring1.csv``, ...): time [s] and every field, written as the
    messages come. Array fields become one column per element (``h[1]``, ``h[2]``, ...); ``/log`` and the
    ``foxglove.Grid`` (the film array again) are left out. Each file is whole or absent (:func:`atomic_output`)."""

    topics = None      # all

    def __init__(self, directory: str | Path, index: RunIndex):
        self.directory = Path(directory)
        self.index = index
        self.written: list[Path] = []
        self._stack = ExitStack()
        self._open: dict[str, tuple] = {}      # topic -> (csv writer, fields) or None (left out)

    def _start(self, topic: str, message: dict):
        if topic == "/log" or self.index.schema_name(topic) == "foxglove.Grid":
            return None
        self.directory.mkdir(parents=True, exist_ok=True)
        fields = [f for f in (self.index.fields(topic) or list(message)) if f in message]
        header = ["time_s"]
        for f in fields:
            value = message[f]
            header += [f"{f}[{j}]" for j in range(1, len(value) + 1)] if isinstance(value, list) else [f]
        path = self.directory / (csv_file_name(topic) + ".csv")
        if path in self.written:           # two topics with one file name: the first keeps it
            return None
        part = self._stack.enter_context(atomic_output(path))
        fh = self._stack.enter_context(open(part, "w", newline=""))
        out = csv.writer(fh)
        out.writerow(header)
        self.written.append(path)
        return out, fields

    def add(self, topic: str, t_ns: int, message: dict) -> None:
        if topic not in self._open:
            self._open[topic] = self._start(topic, message)
        target = self._open[topic]
        if target is None:
            return
        out, fields = target
        row = [repr(int(t_ns) * 1e-9)]
        for f in fields:
            v = message.get(f, float("nan"))
            row += [repr(x) for x in v] if isinstance(v, list) else [repr(v)]
        out.writerow(row)

    def finish(self) -> None:
        self._stack.close()

    def abort(self, exc: BaseException) -> None:
        """Remove the partial files (the pass failed)."""
        self._stack.__exit__(type(exc), exc, exc.__traceback__)
        self.written = []


def progress_bar(desc: str, enabled: bool):
    """(a tqdm bar on stderr over a file's bytes, its ``on_progress(done, size)`` for :func:`twin.mcapio.scan`)."""
    from tqdm import tqdm

    bar = tqdm(total=None, unit="B", unit_scale=True, desc=desc, disable=True if not enabled else None,
               leave=False)   # None: off when stderr is not a terminal

    def on_progress(done: int, size: int) -> None:
        if bar.total is None:
            bar.total = size
        bar.update(done - bar.n)

    return bar, on_progress


def replay_pass(path: str | Path, consumers: list, limits: ReadLimits = ReadLimits(),
                progress: bool = False, index: RunIndex | None = None) -> RunIndex:
    """Read ``path`` once, feeding ``consumers`` (see the module docstring); returns the file's index
    (``index``, filled in, if given: consumers made before the pass may hold it).

    Raises
    ------
    RecordingError
        Not a readable MCAP file, or a message that is not the twin's JSON.
    """
    index = index if index is not None else RunIndex(path=Path(path))
    wanted_all = any(c.topics is None for c in consumers)
    wanted = set().union(*(c.topics for c in consumers if c.topics is not None))
    group: list = []
    bar, on_progress = progress_bar("replay", progress)

    def flush() -> None:
        offset = index.offset_ns
        group.sort(key=lambda m: index.channels[m.channel_id].topic != "/engine")
        for m in group:
            topic = index.channels[m.channel_id].topic
            decoded = index.decode(m)
            for c in consumers:
                if c.topics is None or topic in c.topics:
                    c.add(topic, m.log_time - offset, decoded)
        group.clear()

    def on_message(run: RunIndex, message) -> None:
        channel = run.channels.get(message.channel_id)
        if channel is None or not (wanted_all or channel.topic in wanted):
            return
        if group and message.log_time != group[0].log_time:
            flush()
        group.append(message)

    try:
        scan(path, on_message, limits, index=index, on_progress=on_progress)
        flush()
    except BaseException as exc:
        for c in consumers:
            if hasattr(c, "abort"):
                c.abort(exc)
        raise
    finally:
        bar.close()
    for c in consumers:
        c.finish()
    return index
