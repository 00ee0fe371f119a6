"""Two builds of RingPack.fmu in one process: the second is refused, never run on the first's solver.

Python keeps one module per name, and pythonfmu imports the slave module by
name, so a second RingPack.fmu built from other solver sources would silently
run the first one's solver (fmi_support.provenance).  Here build B differs
from A in one constant of the solver (``ringpack/model_io.py: RA_TO_SIGMA``).
In one process (a subprocess under an address-space limit, through fmpy):
A runs; B must fail to instantiate with a message naming both copies; A keeps
stepping; a second unpacking of A and Engine.fmu of A's build (same sources)
still instantiate and run.
"""
from __future__ import annotations

import json
import subprocess
import sys
import zipfile
from pathlib import Path

CONSTANT = b"RA_TO_SIGMA = 1.1"
DRIVER = r"""
import json, math, resource, sys
resource.setrlimit(resource.RLIMIT_AS, (8 << 30, 8 << 30))
import fmuhelp
from fmuhelp import OMEGA, Slave, ring_inputs
a_path, b_path, engine_path = sys.argv[1:4]
h = math.radians(1.0) / OMEGA
out = {}
a = Slave(a_path, "A")
assert a.initialize() == 0
out["a_steps"] = [a.step(k * h, h, ring_inputs(k, h)) for k in range(3)]
try:
    b = Slave(b_path, "B")
    out["b"] = ["instantiated", b.initialize(), b.step(0.0, h, ring_inputs(0, h))]
except Exception as exc:   # fmpy: "Failed to instantiate model"
    out["b"] = f"refused: {exc}"
out["b_messages"] = [m for s, m in fmuhelp._ROUTES["B"].messages]
out["a_steps"] += [a.step(k * h, h, ring_inputs(k, h)) for k in range(3, 5)]
again = Slave(a_path, "A2")
out["a2"] = [again.initialize(), again.step(0.0, h, ring_inputs(0, h))]
engine = Slave(engine_path, "E")
out["engine"] = [engine.initialize(), engine.step(0.0, 0.02, {"load": 0.5})]
for s in (a, again, engine):
    s.free()
print(json.dumps(out))
"""


def _variant(fmu: Path, target: Path) -> Path:
    """A copy of ``fmu`` whose bundled solver has RA_TO_SIGMA = 1.2 instead of 1.1."""
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as dst:
        for info in src.infolist():
            data = src.read(info)
            if info.filename == "resources/ringpack/model_io.py":
                assert data.count(CONSTANT) == 1
                data = data.replace(CONSTANT, b"RA_TO_SIGMA = 1.2")
            dst.writestr(info, data)
    return target


def test_a_second_build_with_other_solver_sources_is_refused(fmus, tmp_path):
    b = _variant(fmus["RingPack"], tmp_path / "RingPack.fmu")
    here = Path(__file__).parent
    proc = subprocess.run([sys.executable, "-c", DRIVER, str(fmus["RingPack"]), str(b), str(fmus["Engine"])],
                          capture_output=True, text=True, timeout=600, cwd=here)
    assert proc.returncode == 0, proc.stderr[-2000:]
    out = json.loads(proc.stdout.splitlines()[-1])
    assert out["b"].startswith("refused"), out
    assert out["a_steps"] == [0] * 5 and out["a2"] == [0, 0] and out["engine"] == [0, 0], out
    for text in (proc.stderr, " ".join(out["b_messages"])):
        assert "already runs 'ringpack' from" in text and "sources differ" in text, text[-2000:]
