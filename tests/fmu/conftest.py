"""Fixtures of the FMU tests: the three FMUs, lean and standalone, are built once per test session."""
from __future__ import annotations

import pytest

from twin.build import build_fmus


@pytest.fixture(scope="session")
def fmus(tmp_path_factory):
    """``{"RingPack": path, "Engine": path, "Lubricator": path}`` built into a temporary directory."""
    return build_fmus(tmp_path_factory.mktemp("fmus"), smoke=False)


@pytest.fixture(scope="session")
def ringpack_fmu(fmus):
    return fmus["RingPack"]


@pytest.fixture(scope="session")
def standalone_fmus(tmp_path_factory):
    """The three standalone FMUs (their own CPython and packages; about a minute each)."""
    return build_fmus(tmp_path_factory.mktemp("fmus_standalone"), smoke=False, standalone=True)
