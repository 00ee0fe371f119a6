"""The package's public names stay what they are whatever is imported first.

``ringpack`` exports its functions lazily (PEP 562). A submodule named like an
exported function would replace it: ``from ringpack.simulate import x`` used to
bind the module ``ringpack.simulate`` over the function ``simulate``, so that
``ringpack.simulate(model, ...)`` raised "'module' object is not callable"
after it, depending on the import order. Checked in a fresh interpreter, each
submodule imported first.
"""
import subprocess
import sys
from pathlib import Path

import pytest

import ringpack

SRC = Path(__file__).resolve().parents[2] / "fmu_src"


@pytest.mark.parametrize("module", sorted(set(ringpack._PUBLIC.values())))
def test_every_public_name_is_the_object_after_importing_any_submodule_first(module):
    code = (f"import importlib, ringpack; importlib.import_module('ringpack.{module}'); "
            "bad = [n for n in ringpack.__all__ if getattr(ringpack, n) is None or "
            "type(getattr(ringpack, n)).__name__ == 'module']; print(bad); raise SystemExit(1 if bad else 0)")
    run = subprocess.run([sys.executable, "-c", code], env={"PYTHONPATH": str(SRC), "PATH": "/usr/bin:/bin"},
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout + run.stderr


def test_no_submodule_is_named_like_a_public_name():
    modules = {p.stem for p in (SRC / "ringpack").glob("*.py")}
    assert not modules & set(ringpack.__all__), modules & set(ringpack.__all__)
