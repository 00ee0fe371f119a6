"""Fixtures of the twin tests: hand-written modelDescriptions and the three FMUs built once.

The FMUs are built with ``twin.build`` into a session folder (about a minute
once); set ``TWIN_FMU_DIR`` to a folder with already built Engine.fmu,
Lubricator.fmu and RingPack.fmu to skip that.
"""
from __future__ import annotations

import os
import sys
import tomllib
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

REPO = Path(__file__).resolve().parents[2]
DEFAULT = REPO / "models" / "scenario_default.toml"
NAMES = ("Engine", "Lubricator", "RingPack")


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory) -> Path:
    given = os.environ.get("TWIN_FMU_DIR")
    if given:
        path = Path(given)
        missing = [n for n in NAMES if not (path / f"{n}.fmu").is_file()]
        if missing:
            pytest.fail(f"TWIN_FMU_DIR={given} lacks {missing}")
        return path
    try:
        from twin.build import FMUS, FMU_SRC, build_fmus
    except ImportError as exc:   # the FMU builder is not there (yet)
        pytest.skip(f"twin.build not available: {exc}")
    absent = [spec.script for spec in FMUS if not (FMU_SRC / spec.script).is_file()]
    if absent:
        pytest.skip(f"FMU slave scripts not written yet: {absent}")
    out = tmp_path_factory.mktemp("fmus")
    build_fmus(out)
    return out


def write_scenario(directory: Path, fmu_dir: Path, name: str = "short", cycles: float = 1.5,
                   step_deg: float = 3.0, change_at: float = 0.75, algorithm: str = "gauss-seidel",
                   extra: str = "", replace: dict[str, str] | None = None) -> Path:
    """A short variant of the default scenario (FMUs from ``fmu_dir``), written into ``directory``."""
    text = DEFAULT.read_text()
    text = text.replace('name = "default"', f'name = "{name}"')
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
    text += "\n" + extra + "\n[fmu.RingPack.parameters]\ncavitation = 0\n"  # TEMP-DEV
    tomllib.loads(text)
    path = Path(directory) / f"scenario_{name}.toml"
    path.write_text(text)
    return path
