"""Fixtures of the twin tests: hand-written modelDescriptions and the three FMUs built once.

The FMUs are built with ``twin.build`` into a session folder (a few seconds,
once); set ``TWIN_FMU_DIR`` to a folder with already built Engine.fmu,
Lubricator.fmu and RingPack.fmu to skip that.
"""
from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

from twinscenarios import NAMES  # noqa: E402


@pytest.fixture(scope="session")
def fmu_dir(once) -> Path:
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

    def build(folder: Path) -> Path:
        build_fmus(folder)
        return folder

    return once("fmus_twin", build)
