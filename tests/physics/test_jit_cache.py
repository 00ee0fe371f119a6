"""Compiled kernels are cached by content: a copy of the package elsewhere (as an FMU
importer unpacks it) loads them without compiling (issue 2: "the first call after
installation may pay for it once, not every process or FMU instance")."""
import os
import shutil
import subprocess
import sys
from pathlib import Path

import ringpack

PROBE = """
import sys
import numpy as np
import ringpack
from ringpack import BarrelProfile, solve_film
from ringpack.film import evaluate
from ringpack.forcebalance import equilibrium
assert ringpack.__file__.startswith(sys.argv[1]), ringpack.__file__
solve_film(BarrelProfile(3e-3, 0.1, 0.5), 2e-6, 3.0, 0.03, sigma=0.5e-6, flow_factors=True)
print(sum(evaluate.stats.cache_misses.values()), sum(evaluate.stats.cache_hits.values()))
"""


def run_probe(root: Path) -> tuple[int, int]:
    out = subprocess.run([sys.executable, "-c", PROBE, str(root)], env={**os.environ, "PYTHONPATH": str(root)},
                         capture_output=True, text=True, timeout=300, check=True)
    misses, hits = map(int, out.stdout.split())
    return misses, hits


def test_copies_of_the_package_load_cached_kernels(tmp_path):
    src = Path(ringpack.__file__).parent
    copies = []
    for name in ("unpacked_a", "unpacked_b"):
        dst = tmp_path / name / "ringpack"
        shutil.copytree(src, dst, ignore=shutil.ignore_patterns("__pycache__"))
        copies.append(dst.parent)
    run_probe(copies[0])  # fills the cache if this source was never compiled
    misses, hits = run_probe(copies[1])  # another path, new mtimes: must not compile
    assert misses == 0 and hits >= 1
