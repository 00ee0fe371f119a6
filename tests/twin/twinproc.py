"""The ``twin`` command in a child process with a memory and a time limit, and its peak memory.

A regression that reads a whole ``/dev/zero`` or holds every message of a long
recording then fails its test (a MemoryError traceback, or the timeout)
instead of taking the machine down.
"""
from __future__ import annotations

import os
import signal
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


#: Runs in a fresh interpreter: sets the address-space limit, starts the command from there (so the
#: command's peak memory does not include the test process's: a forked child counts the pages it
#: inherited, and the test process holds hundreds of MB after the solver's tests), waits for it and
#: writes its wait status and peak resident memory [KiB] to the file argv[2].
_LAUNCHER = """
import os, resource, sys
memory = int(sys.argv[1])
if memory > 0:
    resource.setrlimit(resource.RLIMIT_AS, (memory, memory))
pid = os.fork()
if pid == 0:
    os.execv(sys.executable, [sys.executable, *sys.argv[3:]])
_, status, usage = os.wait4(pid, 0)
with open(sys.argv[2], "w") as fh:
    fh.write(f"{status} {usage.ru_maxrss}")
"""


def run_twin(args: list[str], cwd: Path, memory: int | None = MEMORY_LIMIT,
             timeout: float = TIME_LIMIT) -> tuple[subprocess.CompletedProcess, int]:
    """``python -m twin ARGS`` in ``cwd`` with RLIMIT_AS = ``memory`` (None: none) and a timeout (then killed).

    Returns (the result, the child's peak resident memory [bytes], from ``wait4``'s rusage of
    that one child, not of every child the test process had). The child is started by a small
    launcher interpreter (:data:`_LAUNCHER`), not forked from the test process: a child forked
    from a process holding 300 MB reports a peak of at least 300 MB whatever it uses itself
    (measured: 70 MB for ``twin replay`` from a bare interpreter, 339 MB from one holding 300 MB
    more). The launcher's own few MB are counted with it.
    """
    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err, \
            tempfile.NamedTemporaryFile("r", suffix=".rusage") as report:
        proc = subprocess.Popen([sys.executable, "-c", _LAUNCHER, str(memory or 0), report.name,
                                 "-m", "twin", *args], cwd=cwd, stdout=out, stderr=err, env=env(),
                                start_new_session=True)

        def kill():
            try:
                os.killpg(proc.pid, signal.SIGKILL)   # the launcher and the command
            except ProcessLookupError:
                pass

        timer = threading.Timer(timeout, kill)
        timer.start()
        try:
            proc.wait()
        finally:
            timer.cancel()
        fields = report.read().split()
        if len(fields) == 2:   # the command's own status and peak
            proc.returncode = os.waitstatus_to_exitcode(int(fields[0]))
            peak = int(fields[1])
        else:                  # the launcher itself was killed (the timeout)
            peak = 0
        out.seek(0)
        err.seek(0)
        result = subprocess.CompletedProcess(proc.args, proc.returncode, out.read().decode(errors="replace"),
                                             err.read().decode(errors="replace"))
    return result, peak * 1024


def one_line(proc: subprocess.CompletedProcess) -> str:
    """The one stderr line of a failed command (exit 1, no traceback), asserted."""
    err = proc.stderr.strip()
    assert proc.returncode == 1, (proc.returncode, err[-2000:])
    assert "Traceback" not in err and len(err.splitlines()) == 1, err[-2000:]
    return err
