"""Scenario files are checked as untrusted input: crafted files and a bounded fuzz.

``load_scenario`` must end in a Scenario or a ``ScenarioError`` naming the file
(the CLI prints it in one line) -- never another exception, a hang on a device
file or FIFO, or a read of a file larger than the limit. (A scenario still
names the FMUs to run, and FMUs are programs: see docs/security.md.)
"""
from __future__ import annotations

import datetime
import json
import math
import os
import tomllib

import numpy as np
import pytest

from twinfakes import fake_descriptions
from twinfuzz import outcomes
from twinscenarios import DEFAULT
from twin.errors import ScenarioError
from twin.scenario import MAX_SCENARIO_BYTES, load_scenario
from twin.system import resolve

TEXT = DEFAULT.read_text(encoding="utf-8")


def _write(tmp_path, text, name="s.toml"):
    path = tmp_path / "models" / name
    path.parent.mkdir(exist_ok=True)
    path.write_text(text, encoding="utf-8")
    return path


@pytest.mark.parametrize("text,words", [
    ("a = " + "[" * 3000 + "]" * 3000, "nested too deeply"),
    ("a = " + "{b = " * 3000 + "1" + "}" * 3000, "nested too deeply"),
    (TEXT.replace('file = "../build/fmus/Engine.fmu"', 'file = "../build/\\u0000.fmu"'), "fmu.Engine.file"),
    (TEXT.replace("[fmu.Engine.parameters]", '[fmu.Engine.parameters]\nmodel_file = { path = "a\\u0000" }'),
     "fmu.Engine.parameters.model_file.path"),
    (TEXT.replace('file = "runs/{name}.mcap"', 'file = "runs/\\u0000.mcap"'), "record.file"),
    (TEXT.replace("cycles = 8.0", "cycles = " + "9" * 400), "run.cycles"),
    (TEXT.replace("cycles = 8.0", "cycles = " + "9" * 5000), "not valid TOML"),
    (TEXT.replace("cycles = 8.0", "duration_s = 1e300"), "run.duration_s"),
    (TEXT.replace("cycles = 8.0", "cycles = 8.0\nstart_s = 1e300").replace("step_deg = 1.0", "step_deg = 1.0"),
     "run.start_s"),
    (TEXT.replace("cycles = 8.0", "cycles = 1979-05-27T07:32:00Z"), "run.cycles"),
])
def test_crafted_scenarios_are_scenario_errors(tmp_path, text, words):
    with pytest.raises(ScenarioError, match=words.replace(".", r"\.")) as info:
        load_scenario(_write(tmp_path, text))
    assert str(info.value).startswith(str(tmp_path))


def test_device_files_fifos_and_huge_files_are_not_read(tmp_path):
    with pytest.raises(ScenarioError, match="not a regular file"):
        load_scenario("/dev/zero")
    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)
    with pytest.raises(ScenarioError, match="not a regular file"):
        load_scenario(fifo)
    big = _write(tmp_path, TEXT + "#" * MAX_SCENARIO_BYTES, "big.toml")
    with pytest.raises(ScenarioError, match=f"limit of {MAX_SCENARIO_BYTES} bytes"):
        load_scenario(big)


# ------------------------------------------------------------------ fuzz
def _toml(value) -> str:
    """A TOML value (inline tables and arrays) for ``value``."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value) if math.isfinite(value) else ("nan" if math.isnan(value) else
                                                           ("inf" if value > 0 else "-inf"))
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, datetime.datetime):
        return value.isoformat()
    if isinstance(value, list):
        return "[" + ", ".join(map(_toml, value)) + "]"
    return "{" + ", ".join(f"{json.dumps(k)} = {_toml(v)}" for k, v in value.items()) + "}"


def _document(data: dict) -> str:
    return "\n".join(f"{json.dumps(k)} = {_toml(v)}" for k, v in data.items()) + "\n"


LEAVES = [0, -1, 1, 1e308, -1e308, 10 ** 30, 0.5, math.nan, math.inf, "", "x", "\u0000", "../../x", "/dev/zero",
          "x" * 5000, "Engine.crank_angle", "RingPack.nope", "load", "/dup", True, False, [], {}, ["a", 1],
          {"path": "\u0000"}, {"path": "/dev/zero"}, {"x": {"y": [1, {"z": 2}]}},
          datetime.datetime(1979, 5, 27, 7, 32)]


def _leaves(node, path=()):
    if isinstance(node, dict):
        for k, v in node.items():
            yield path + (k,)
            yield from _leaves(v, path + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield path + (i,)
            yield from _leaves(v, path + (i,))


def _mutant(data: dict, rng) -> dict:
    data = json.loads(json.dumps(data))       # (the default scenario has no dates or NaN)
    for _ in range(int(rng.integers(1, 4))):
        paths = list(_leaves(data))
        path = paths[int(rng.integers(len(paths)))]
        parent = data
        for key in path[:-1]:
            parent = parent[key]
        choice = int(rng.integers(4))
        if choice == 0 and isinstance(parent, dict):
            del parent[path[-1]]
        elif choice == 1 and isinstance(parent, dict):
            parent["unknown_" + str(int(rng.integers(100)))] = LEAVES[int(rng.integers(len(LEAVES)))]
        else:
            parent[path[-1]] = LEAVES[int(rng.integers(len(LEAVES)))]
    return data


def test_fuzzed_scenarios_load_or_name_file_and_key(tmp_path):
    """Mutants are read, and those read are resolved against the interfaces, or refused with the file named."""
    base = tomllib.loads(TEXT)
    descriptions = fake_descriptions(tmp_path)
    assert load_scenario(_write(tmp_path, _document(base))).name == "default"   # the emitter is faithful
    rng = np.random.default_rng(11)
    counts = {"read": 0, "refused": 0}
    for _ in range(400):
        path = _write(tmp_path, _document(_mutant(base, rng)))
        try:
            resolve(load_scenario(path), descriptions)
            counts["read"] += 1
        except ScenarioError as exc:
            assert str(exc).startswith(str(path)), exc
            counts["refused"] += 1
    texts = []
    for _ in range(200):                                      # and edits of the text itself
        text = bytearray(TEXT.encode())
        for _ in range(int(rng.integers(1, 6))):
            pos = int(rng.integers(len(text)))
            text[pos:pos + 1] = bytes([int(rng.choice(list(b"\"'[]{}=#.\n\\ 0x,")))])
        texts.append(bytes(text))
    edited = outcomes(tmp_path / "models" / "s.toml", texts, load_scenario, ScenarioError)
    counts = {k: counts[k] + edited[k] for k in counts}
    assert counts["refused"] > 300 and counts["read"] > 10, counts
