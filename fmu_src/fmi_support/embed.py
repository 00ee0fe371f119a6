"""Find numpy/scipy/numba when the FMU runs inside a non-Python host.

In a C/C++ importer (ecos, libcosim's ``cosim`` CLI, Simulink, ...) the
pythonfmu binary starts an embedded Python 3.11 whose ``sys.path`` holds only
that interpreter's standard library and its own site-packages, not the
virtual environment the FMU was built in.  Before a slave module imports
numpy it calls :func:`activate`, which -- only if numpy is not importable --
adds the site-packages of

1. the environment named by ``$RINGPACK_FMU_PYTHON_ENV`` (a venv or Python
   prefix; several may be separated by ``os.pathsep``), else
2. the environment recorded in ``resources/fmu_build.json`` at build time,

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


def activate(resources: str | None = None, module: str = "numpy") -> list[str]:
    """Make ``module`` importable by adding an environment's site-packages.

    Parameters
    ----------
    resources : str or None
        The FMU's resources directory (holds the build manifest).
    module : str
        Module that must become importable.

    Returns
    -------
    list of str
        Site directories added (empty if ``module`` was importable already).
    """
    if importlib.util.find_spec(module) is not None:
        return []
    added: list[str] = []
    envs = [e for e in os.environ.get(ENV_VAR, "").split(os.pathsep) if e]
    for prefix in envs + _recorded_environment(resources):
        for sitedir in _site_packages(prefix):
            if sitedir not in sys.path:
                site.addsitedir(sitedir)
                added.append(sitedir)
        importlib.invalidate_caches()
        if importlib.util.find_spec(module) is not None:
            break
    return added
