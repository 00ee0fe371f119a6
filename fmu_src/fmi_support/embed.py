"""Find numpy/scipy/numba when the FMU runs inside a non-Python host.

In a C/C++ importer (ecos, libcosim's ``cosim`` CLI, Simulink, ...) the
pythonfmu binary starts an embedded Python 3.11 whose ``sys.path`` holds only
that interpreter's standard library and its own site-packages, not the
virtual environment the FMU was built in.  Before a slave module imports
numpy it calls :func:`activate`, which adds, in front of the interpreter's own
site-packages, the site-packages of

1. the environment named by ``$RINGPACK_FMU_PYTHON_ENV`` (a venv or Python
   prefix; several may be separated by ``os.pathsep``), else
2. the environment recorded in ``resources/fmu_build.json`` at build time,
   if numpy, scipy or numba is not importable otherwise,

using :func:`site.addsitedir` (so ``.pth`` files of editable installs work).
``PYTHONPATH`` works as well, as for any Python.  The host must also load
``libpython3.11.so.1.0`` (see the README: ``LD_PRELOAD``).
"""
from __future__ import annotations

import importlib.util
import json
import os
import site
import sys

__all__ = ["activate", "ENV_VAR", "MANIFEST"]

#: Environment variable naming the Python environment to use in non-Python hosts.
ENV_VAR = "RINGPACK_FMU_PYTHON_ENV"
#: Build manifest written into the FMU's resources by ``twin.build``.
MANIFEST = "fmu_build.json"
#: Modules the slaves need from the environment.
REQUIRED = ("numpy", "scipy", "numba")


def _site_packages(prefix: str) -> list[str]:
    version = f"python{sys.version_info.major}.{sys.version_info.minor}"
    candidates = [os.path.join(prefix, "lib", version, "site-packages"),
                  os.path.join(prefix, "Lib", "site-packages")]
    return [c for c in candidates if os.path.isdir(c)]


def _recorded_environment(resources: str | None) -> list[str]:
    if not resources:
        return []
    try:
        with open(os.path.join(resources, MANIFEST), encoding="utf-8") as fh:
            manifest = json.load(fh)
    except (OSError, ValueError):
        return []
    env = manifest.get("python_env")
    return [env] if isinstance(env, str) else []


def _missing(modules) -> list[str]:
    return [m for m in modules if importlib.util.find_spec(m) is None]


def activate(resources: str | None = None, modules=REQUIRED) -> list[str]:
    """Make ``modules`` importable by putting an environment's site-packages first on ``sys.path``.

    Parameters
    ----------
    resources : str or None
        The FMU's resources directory (holds the build manifest); it stays first on
        ``sys.path`` so the bundled packages win.
    modules : sequence of str
        Modules that must be importable.

    Returns
    -------
    list of str
        ``sys.path`` entries added (empty if everything was importable already).

    Notes
    -----
    An explicitly named environment (``$RINGPACK_FMU_PYTHON_ENV``) is always
    added; the recorded one only when something is missing.  The added entries
    go in front of the interpreter's own site-packages, so that numpy, numba
    and llvmlite come from one consistent environment.
    """
    explicit = [e for e in os.environ.get(ENV_VAR, "").split(os.pathsep) if e]
    if not explicit and not _missing(modules):
        return []
    added: list[str] = []
    for prefix in explicit + _recorded_environment(resources):
        before = list(sys.path)
        for sitedir in _site_packages(prefix):
            site.addsitedir(sitedir)
        new = [p for p in sys.path if p not in before]
        for p in new:
            sys.path.remove(p)
        at = sys.path.index(resources) + 1 if resources in sys.path else 0
        sys.path[at:at] = new
        added += new
        importlib.invalidate_caches()
        if not _missing(modules):
            break
    return added
