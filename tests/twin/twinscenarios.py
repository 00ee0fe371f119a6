"""Scenario files for the twin tests: short variants of the default scenario."""
from __future__ import annotations

import re
import tomllib
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
DEFAULT = REPO / "models" / "scenario_default.toml"
NETWORK = REPO / "models" / "scenario_network.toml"
NAMES = ("Engine", "Lubricator", "RingPack")


def polled_run(out: Path):
    """The run file ``out`` of a running ``twin run`` as far as it is on disk now: an empty
    :class:`twin.mcapio.RunFile` while there is no file yet or it holds only the MCAP magic (the
    writer process puts its header on disk with the first chunk); any other read error raises."""
    from twin.errors import RecordingError
    from twin.mcapio import RunFile, read_run

    try:
        return read_run(out)
    except RecordingError as exc:
        if not Path(out).exists() or "only the MCAP magic" in str(exc):
            return RunFile(path=Path(out))
        raise


def write_scenario(directory: Path, fmu_dir: Path, name: str = "short", cycles: float = 1.5,
                   step_deg: float = 3.0, change_at: float = 0.75, algorithm: str = "gauss-seidel",
                   extra: str = "", replace: dict[str, str] | None = None, source: Path = DEFAULT) -> Path:
    """A short variant of the default scenario, or of ``source`` (a scenario laid out like it, e.g.
    :data:`NETWORK`), with the FMUs from ``fmu_dir``, written into ``directory``."""
    text = source.read_text()
    text = re.sub(r'^name = "[^"]*"', f'name = "{name}"', text, count=1, flags=re.M)   # [scenario] name
    text = text.replace("cycles = 8.0 ", f"cycles = {cycles} ")
    text = text.replace("step_deg = 1.0 ", f"step_deg = {step_deg} ")
    text = text.replace('algorithm = "gauss-seidel"', f'algorithm = "{algorithm}"')
    text = text.replace("at = 4.0 ", f"at = {change_at} ")
    for n in NAMES:
        text = text.replace(f'file = "../build/fmus/{n}.fmu"', f'file = "{(Path(fmu_dir) / (n + ".fmu")).as_posix()}"')
    text = text.replace('file = "runs/{name}.mcap"', f'file = "{(Path(directory) / "{name}.mcap").as_posix()}"')
    for old, new in (replace or {}).items():
        assert old in text, old
        text = text.replace(old, new)
    text += "\n" + extra
    tomllib.loads(text)
    path = Path(directory) / f"scenario_{name}.toml"
    path.write_text(text)
    return path


def assert_replay_equals_memory(system, run, memory) -> None:
    """Every recorded channel, read back, equals the in-memory observer's values bit for bit (NaN too)."""
    import numpy as np

    for ch in system.channels:
        times, msgs = run.topic(ch.topic)
        assert len(msgs) > 1
        for f in ch.fields:
            got = np.array([m[f.name] for m in msgs], dtype=float).reshape(len(msgs), -1)
            for j, v in enumerate(f.variables):
                t_mem, v_mem = memory.series(f"{ch.instance}.{v}")
                at = dict(zip(t_mem.tolist(), v_mem.tolist()))
                want = np.array([at[int(t)] for t in times])      # log time 0 = the run start here
                np.testing.assert_array_equal(got[:, j], want, err_msg=f"{ch.topic}.{f.name}")  # NaN == NaN


def assert_failed_file_names(path: Path, word: str) -> None:
    """The MCAP file of a failed run is whole (finish() ran) and its outcome and /log name ``word``."""
    import json

    from mcap.reader import make_reader

    with open(path, "rb") as fh:
        reader = make_reader(fh)
        assert reader.get_summary() is not None                 # finish() ran: the file is whole
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        logs = [json.loads(m.data)["message"] for _, c, m in reader.iter_messages(topics=["/log"])]
    assert meta["outcome"]["status"] == "failed" and word in meta["outcome"]["message"]
    assert any(word in text for text in logs)
