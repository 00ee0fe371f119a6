"""The ``twin`` command in a child process with a memory and a time limit, and its peak memory.

A regression that reads a whole ``/dev/zero`` or holds every message of a long
recording then fails its test (a MemoryError traceback, or the timeout)
instead of taking the machine down.
"""
from __future__ import annotations

import os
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


#: The child: set the address-space limit, note the peak resident memory of its own image at exit
#: (``VmHWM``), run ``python -m twin``. Its own image, because the ``ru_maxrss`` of a forked child
#: carries the parent's resident size at the fork across the exec (Linux keeps the high-water mark
#: in the process, not the image): the test process, grown by the suite's compiled kernels, would
#: be measured instead of the command (it was: 306 MB "peaks" of a replay late in the suite).
_CHILD = """
import atexit, resource, runpy, sys
hwm_file, memory = sys.argv[1], int(sys.argv[2])
if memory > 0:
    resource.setrlimit(resource.RLIMIT_AS, (memory, memory))
def _note():
    with open("/proc/self/status") as f:
        kb = next(line.split()[1] for line in f if line.startswith("VmHWM:"))
    with open(hwm_file, "w") as f:
        f.write(kb)
atexit.register(_note)
sys.argv = ["twin", *sys.argv[3:]]
runpy.run_module("twin", run_name="__main__", alter_sys=True)
"""


def run_twin(args: list[str], cwd: Path, memory: int | None = MEMORY_LIMIT,
             timeout: float = TIME_LIMIT) -> tuple[subprocess.CompletedProcess, int]:
    """``python -m twin ARGS`` in ``cwd`` with RLIMIT_AS = ``memory`` (None: none) and a timeout (then killed).

    Returns (the result, the child's peak resident memory [bytes]: the ``VmHWM`` of its own image,
    or, where it could not note it (killed), ``wait4``'s rusage of that one child).
    """
    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err, \
            tempfile.TemporaryDirectory() as note_dir:
        note = Path(note_dir) / "hwm"
        proc = subprocess.Popen([sys.executable, "-c", _CHILD, str(note), str(memory or 0), *args], cwd=cwd,
                                stdout=out, stderr=err, env=env())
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
        peak = int(note.read_text()) * 1024 if note.exists() and note.read_text().strip() else usage.ru_maxrss * 1024
    return result, peak


def one_line(proc: subprocess.CompletedProcess) -> str:
    """The one stderr line of a failed command (exit 1, no traceback), asserted."""
    err = proc.stderr.strip()
    assert proc.returncode == 1, (proc.returncode, err[-2000:])
    assert "Traceback" not in err and len(err.splitlines()) == 1, err[-2000:]
    return err
