"""Fixtures of the FMU tests: the three FMUs are built once per test session."""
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
