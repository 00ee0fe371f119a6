"""The ``twin`` command in a child process with a memory and a time limit, and its peak memory.

A regression that reads a whole ``/dev/zero`` or holds every message of a long
recording then fails its test (a MemoryError traceback, or the timeout)
instead of taking the machine down.
"""
from __future__ import annotations

import os
import resource
import subprocess
import sys
import tempfile
import threading
from pathlib import Path

from twinscenarios import REPO

#: Address space a child may map: the interpreter with numpy, fmpy and matplotlib needs < 600 MB. [bytes]
MEMORY_LIMIT = 1 << 30
#: Wall time a child may take (generous: a loaded 2-core machine). [s]
TIME_LIMIT = 300


def env() -> dict:
    """The environment of the child: the project's packages on the path."""
    out = dict(os.environ)
    out["PYTHONPATH"] = os.pathsep.join([str(REPO), str(REPO / "fmu_src"), out.get("PYTHONPATH", "")])
    return out


def run_twin(args: list[str], cwd: Path, memory: int | None = MEMORY_LIMIT,
             timeout: float = TIME_LIMIT) -> tuple[subprocess.CompletedProcess, int]:
    """``python -m twin ARGS`` in ``cwd`` with RLIMIT_AS = ``memory`` (None: none) and a timeout (then killed).

    Returns (the result, the child's peak resident memory [bytes], from ``wait4``'s rusage of
    that one child, not of every child the test process had).
    """
    def limit():
        if memory is not None:
            resource.setrlimit(resource.RLIMIT_AS, (memory, memory))

    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
        proc = subprocess.Popen([sys.executable, "-m", "twin", *args], cwd=cwd, stdout=out, stderr=err, env=env(),
                                preexec_fn=limit)
        timer = threading.Timer(timeout, proc.kill)
        timer.start()
        try:
            _, status, usage = os.wait4(proc.pid, 0)
        finally:
            timer.cancel()
        proc.returncode = os.waitstatus_to_exitcode(status)
        out.seek(0)
        err.seek(0)
        result = subprocess.CompletedProcess(proc.args, proc.returncode, out.read().decode(errors="replace"),
                                             err.read().decode(errors="replace"))
    return result, usage.ru_maxrss * 1024


def one_line(proc: subprocess.CompletedProcess) -> str:
    """The one stderr line of a failed command (exit 1, no traceback), asserted."""
    err = proc.stderr.strip()
    assert proc.returncode == 1, (proc.returncode, err[-2000:])
    assert "Traceback" not in err and len(err.splitlines()) == 1, err[-2000:]
    return err
