"""The lean FMUs in a minimal C host: clean exit, any Python first on PATH, and clear messages.

The host (tests/fmu/nativehost.py: instantiate, initialise, steps, terminate,
free, exit without dlclose -- what most C++ importers do) aborted with
``free(): corrupted unsorted chunks`` with the stock pythonfmu 0.7.0 binary
once numpy and scipy were loaded (see fmi_support.binary); it must exit 0,
also when it does unload the library.  The FMU's launcher
(fmi_support/launcher.c) sets the embedded interpreter's home from the
environment the FMU uses, so Debian's ``python3`` first on PATH and no
environment variable at all must work; when no usable Python is there, the
reason must reach stderr and the host's logger with logging off.  Needs a C
compiler; skipped without one (ecos in test_fmu_importers covers a C++ host).
"""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from nativehost import compile_host, hidden_python, lines, namespace_reason, run_host, unpack

STEPS = "".join(f"step {k * 0.01!r} 0.01\n" for k in range(3))


@pytest.fixture(scope="module")
def host(tmp_path_factory):
    return compile_host(tmp_path_factory.mktemp("native"))


@pytest.fixture(scope="module")
def ringpack_dir(fmus, tmp_path_factory):
    return unpack(fmus["RingPack"], tmp_path_factory.mktemp("ringpack_unpacked"))


def _assert_ok(proc):
    assert proc.returncode == 0, f"exit status {proc.returncode}: {proc.stdout[-1500:]} {proc.stderr[-1500:]}"
    assert "statuses 0" in proc.stdout


@pytest.mark.parametrize("unload", [False, True])
def test_native_host_exits_cleanly(host, ringpack_dir, unload):
    _assert_ok(run_host(host, ringpack_dir, STEPS, unload=unload))


@pytest.mark.parametrize("name", ["RingPack", "Engine", "Lubricator"])
def test_lean_fmu_needs_no_variable_whatever_python_comes_first_on_path(host, fmus, tmp_path, name):
    # the build environment is recorded in the FMU; Debian's python3 (if any) comes first on PATH
    command = lambda c: ["env", "-i", "PATH=/usr/bin:/bin", *c]   # noqa: E731
    _assert_ok(run_host(host, unpack(fmus[name], tmp_path), STEPS, wrap=command))


def _assert_says(proc, *words):
    """Instantiation failed and the reason, with every word, is on stderr and in the host's log."""
    assert proc.returncode == 3 and "instantiate failed" in proc.stdout, proc.stdout + proc.stderr
    logged = " ".join(" ".join(f) for f in lines(proc, "log"))
    for text in (proc.stderr, logged):
        for word in words:
            assert word in text, f"{word!r} not in {text!r}"


def test_lean_fmu_says_what_it_needs_when_the_named_environment_is_missing(host, ringpack_dir):
    command = lambda c: ["env", "-i", "RINGPACK_FMU_PYTHON_ENV=/nonexistent/venv", *c]   # noqa: E731
    proc = run_host(host, ringpack_dir, STEPS, wrap=command)   # loggingOn = false
    _assert_says(proc, "RINGPACK_FMU_PYTHON_ENV=/nonexistent/venv", "CPython 3.11", "--standalone")


def test_lean_fmu_says_it_needs_python_3_11(host, ringpack_dir, tmp_path):
    other = tmp_path / "py312env"             # a venv of another Python: no libpython3.11 in its base
    (other / "bin").mkdir(parents=True)
    (other / "pyvenv.cfg").write_text(f"home = {tmp_path / 'base' / 'bin'}\nversion = 3.12.1\n")
    command = lambda c: ["env", "-i", f"RINGPACK_FMU_PYTHON_ENV={other}", *c]   # noqa: E731
    _assert_says(run_host(host, ringpack_dir, STEPS, wrap=command), "not a CPython 3.11 environment",
                 "libpython3.11.so.1.0", "--standalone")


def test_lean_fmu_says_which_packages_are_missing(host, ringpack_dir, tmp_path):
    reason = namespace_reason()
    if reason:
        pytest.skip(reason)
    bare = tmp_path / "bare"                  # CPython 3.11 without numpy or numba
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(bare)], check=True)
    # the build environment the FMU falls back to is hidden: only the bare venv is left
    command = lambda c: hidden_python(c, hide=[sys.prefix], env={"RINGPACK_FMU_PYTHON_ENV": str(bare)})  # noqa: E731
    _assert_says(run_host(host, ringpack_dir, STEPS, wrap=command), "missing: numpy, numba",
                 "CPython 3.11", "RINGPACK_FMU_PYTHON_ENV", "--standalone")


def test_lean_fmu_says_it_needs_python_3_11_in_a_process_with_another_python(host, ringpack_dir):
    other = sorted(Path(sys.base_prefix).parent.glob("3.1[2-9]*/lib/libpython3.1[2-9].so.1.0"))
    if not other:
        pytest.skip(f"no other CPython shared library beside {sys.base_prefix} to load into the host")
    command = lambda c: ["env", "-i", f"LD_PRELOAD={other[0]}", *c]   # noqa: E731 (as a 3.12 host would)
    _assert_says(run_host(host, ringpack_dir, STEPS, wrap=command), "needs CPython 3.11", "Python 3.1")
