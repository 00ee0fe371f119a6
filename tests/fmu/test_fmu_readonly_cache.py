"""The standalone RingPack.fmu unpacked read-only and run by an unprivileged user (ringpack.kernel_cache).

The FMU is unpacked by root into a directory nobody else may write to, and run
in the C host (nativehost.py) as ``nobody`` (``setpriv``), with
``NUMBA_CPU_NAME=generic`` so that the bundled kernels do not fit (numba keys
them by CPU) and must be compiled and saved:

* with a writable home: the kernels go to ``~/.cache/ringpack/numba``, seeded
  from the bundled ones, and a warning in the log says so;
* with no home: to ``<tmp>/ringpack-numba-<uid>``;
* with nothing writable (a private mount namespace in which the temporary
  directories are read-only): a clear failure naming the paths tried and
  ``RINGPACK_CACHE_DIR`` -- and, with kernels that fit, the read-only bundled
  cache serves as before, nothing written.

Needs root (setpriv, unshare); skipped otherwise.  Every host runs under an
address-space limit.
"""
from __future__ import annotations

import os
import shlex
import shutil
import subprocess
import tempfile
from pathlib import Path

import pytest
from nativehost import compile_host, lines, namespace_reason, run_host, unpack

NOBODY = 65534
STEPS = "".join(f"set 1 12.88\nset 0 {k * 0.0087266!r}\nstep {k * 6.775e-4!r} 6.775e-4\n" for k in range(2))


@pytest.fixture(scope="module")
def readonly(standalone_fmus):
    """(host, unpacked FMU) below a root-owned directory that ``nobody`` can read but not write."""
    if os.geteuid() != 0 or shutil.which("setpriv") is None:
        pytest.skip("needs root and setpriv to run the FMU as an unprivileged user")
    base = Path(tempfile.mkdtemp(prefix="ringpack_readonly_", dir="/var/tmp"))
    try:
        os.chmod(base, 0o755)
        host = compile_host(base)
        unpacked = unpack(standalone_fmus["RingPack"], base / "fmu")
        for directory, dirs, files in os.walk(base):
            for name in files:
                path = os.path.join(directory, name)
                os.chmod(path, 0o555 if os.access(path, os.X_OK) else 0o444)
            os.chmod(directory, 0o555)
        yield host, unpacked
    finally:
        for directory, dirs, files in os.walk(base):
            os.chmod(directory, 0o755)
        shutil.rmtree(base, ignore_errors=True)


def _as_nobody(env: dict, setup: str = ""):
    """Wrap a command: (optionally a private mount namespace running ``setup``,) then ``nobody``, ``env -i``."""
    def wrap(command):
        inner = ["setpriv", f"--reuid={NOBODY}", f"--regid={NOBODY}", "--clear-groups", "env", "-i",
                 *(f"{k}={v}" for k, v in env.items()), *command]
        if not setup:
            return inner
        return ["unshare", "-m", "--propagation", "private", "sh", "-c",
                f"{setup} cd / && exec {' '.join(shlex.quote(a) for a in inner)}"]
    return wrap


def _warnings(proc) -> str:
    return " ".join(" ".join(f[1:]) for f in lines(proc, "log") if f[0] == "1")


def test_kernels_go_to_the_users_cache_when_the_bundled_one_is_read_only(readonly, tmp_path):
    host, unpacked = readonly
    home = Path(tempfile.mkdtemp(prefix="ringpack_home_", dir="/var/tmp"))
    try:
        os.chown(home, NOBODY, NOBODY)
        env = {"HOME": str(home), "PATH": "/usr/bin:/bin", "NUMBA_CPU_NAME": "generic"}
        proc = run_host(host, unpacked, STEPS, wrap=_as_nobody(env), limited=True, timeout=900)
        assert proc.returncode == 0, f"exit status {proc.returncode}: {proc.stdout[-1500:]} {proc.stderr[-1500:]}"
        assert lines(proc, "step") == [["0"], ["0"]]
        cache = home / ".cache" / "ringpack" / "numba"
        assert "is not writable" in _warnings(proc) and str(cache) in _warnings(proc), proc.stdout[-1500:]
        bundled = Path(unpacked[0]).parents[2] / "resources" / "numba_cache"
        digest = next(p.name for p in bundled.iterdir())
        written = list((cache / digest).iterdir())
        assert len(written) > len(list((bundled / digest).iterdir()))   # seeded, plus kernels for "generic"
        assert all(p.stat().st_uid == NOBODY for p in written)
    finally:
        shutil.rmtree(home, ignore_errors=True)


def test_kernels_go_to_a_private_temporary_cache_without_a_home(readonly):
    host, unpacked = readonly
    tmp = Path(tempfile.mkdtemp(prefix="ringpack_tmp_", dir="/var/tmp"))
    try:
        os.chown(tmp, NOBODY, NOBODY)
        env = {"HOME": "/nonexistent", "PATH": "/usr/bin:/bin", "TMPDIR": str(tmp)}
        proc = run_host(host, unpacked, STEPS, wrap=_as_nobody(env), limited=True, timeout=900)
        assert proc.returncode == 0, f"exit status {proc.returncode}: {proc.stdout[-1500:]} {proc.stderr[-1500:]}"
        private = tmp / f"ringpack-numba-{NOBODY}"
        assert str(private) in _warnings(proc), proc.stdout[-1500:]
        assert private.stat().st_mode & 0o777 == 0o700 and private.stat().st_uid == NOBODY
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


READ_ONLY_TMP = ("mount -t tmpfs -o ro,size=1m none /tmp && mount --bind /var/tmp /var/tmp && "
                 "mount -o remount,bind,ro /var/tmp &&")


def test_nothing_writable_fails_naming_the_paths_and_serves_when_the_kernels_fit(readonly):
    host, unpacked = readonly
    reason = namespace_reason()
    if reason:
        pytest.skip(reason)
    env = {"HOME": "/nonexistent", "PATH": "/usr/bin:/bin", "NUMBA_CPU_NAME": "generic"}
    proc = run_host(host, unpacked, STEPS, wrap=_as_nobody(env, READ_ONLY_TMP), limited=True, timeout=900)
    errors = " ".join(" ".join(f[1:]) for f in lines(proc, "log") if int(f[0]) >= 2)
    assert proc.returncode != 0 and ["0"] not in lines(proc, "step"), proc.stdout[-1500:] + proc.stderr[-800:]
    for phrase in ("no cache directory is writable", "resources/numba_cache", "/nonexistent/.cache/ringpack",
                   "no writable temporary directory", "RINGPACK_CACHE_DIR"):
        assert phrase in errors and phrase in proc.stderr, errors[-2000:]
    del env["NUMBA_CPU_NAME"]                        # the bundled kernels fit: read-only is enough
    proc = run_host(host, unpacked, STEPS, wrap=_as_nobody(env, READ_ONLY_TMP), limited=True, timeout=900)
    assert proc.returncode == 0, f"exit status {proc.returncode}: {proc.stdout[-1500:]} {proc.stderr[-1500:]}"
    assert "is not writable" not in _warnings(proc)
