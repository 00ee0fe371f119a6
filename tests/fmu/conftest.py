"""Fixtures of the FMU tests: the three FMUs, lean and standalone, are built once per test session."""
from __future__ import annotations

import pytest

from twin.build import build_fmus


@pytest.fixture(scope="session")
def fmus(once):
    """``{"RingPack": path, "Engine": path, "Lubricator": path}`` built into a temporary directory."""
    return once("fmus_lean", lambda folder: build_fmus(folder, smoke=False))


@pytest.fixture(scope="session")
def ringpack_fmu(fmus):
    return fmus["RingPack"]


@pytest.fixture(scope="session")
def standalone_fmus(once):
    """The three standalone FMUs (their own CPython and packages; about a minute each)."""
    return once("fmus_standalone", lambda folder: build_fmus(folder, smoke=False, standalone=True))
