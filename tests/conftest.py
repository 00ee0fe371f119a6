"""Fixtures of all the tests: a session fixture built once even when pytest-xdist runs the tests in workers.

``make test`` runs the suite in two pytest-xdist workers (``-n 2 --dist
loadfile``: each test file in one worker). A session fixture then runs once
per worker; the expensive ones (the standalone FMUs, the quick studies) go
through :func:`once`, so that the first worker builds and the other waits for
it and reads the result (the pattern of pytest-xdist's documentation, with
``fcntl.flock`` as the lock).
"""
from __future__ import annotations

import fcntl
import os
import pickle
from pathlib import Path
from typing import Callable

import pytest

# The installed pythonfmu, imported before any test runs: an FMU instantiated in a test process puts its
# own copy (resources/pythonfmu, without the build binaries) first on sys.path, so a first import after
# that would take the FMU's copy and twin.build would pack FMUs without their binary. Which tests a worker
# runs first depends on the scheduling; this makes it not matter.
import pythonfmu.builder  # noqa: E402,F401


def _once(tmp_path_factory, name: str, make: Callable[[Path], object]):
    if not os.environ.get("PYTEST_XDIST_WORKER"):        # one process: nothing to share
        return make(tmp_path_factory.mktemp(name))
    shared = tmp_path_factory.getbasetemp().parent      # the session's folder, above every worker's own
    folder, result = shared / name, shared / f"{name}.pickle"
    with open(shared / f"{name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)                 # released when the file closes
        if result.is_file():
            return pickle.loads(result.read_bytes())
        folder.mkdir(exist_ok=True)
        value = make(folder)
        result.write_bytes(pickle.dumps(value))
        return value


@pytest.fixture(scope="session")
def once(tmp_path_factory):
    """``once(name, make)``: ``make(folder)`` run once per test session, whatever the number of workers.

    ``make`` gets an empty folder of its own and returns a picklable value
    (paths into that folder, summaries); a failing ``make`` fails every test
    that asks for it, in each worker.
    """
    return lambda name, make: _once(tmp_path_factory, name, make)
