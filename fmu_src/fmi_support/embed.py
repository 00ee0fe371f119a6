"""Find numpy & co. when the FMU runs inside a host, and say what is missing.

The FMU's native launcher (``fmi_support/launcher.c``) starts the embedded
CPython 3.11 (or finds the host's); this module, imported by each slave
module before numpy, makes the packages the slave needs importable.  Before a
slave module imports numpy it calls :func:`activate`, which adds, in front of
the interpreter's own site-packages, the site-packages of

1. the environment named by ``$RINGPACK_FMU_PYTHON_ENV`` (a venv or Python
   prefix; several may be separated by ``os.pathsep``), always; then, while a
   needed module is still missing,
2. the runtime bundled in a standalone FMU (``resources/python``), and
3. the environment recorded in ``resources/fmu_build.json`` at build time,

using :func:`site.addsitedir` (so ``.pth`` files of editable installs work).
``PYTHONPATH`` works as well, as for any Python.  If a module is still missing,
:func:`activate` raises an ``ImportError`` that says what the FMU needs (Python
version, packages, ``$RINGPACK_FMU_PYTHON_ENV`` or the standalone build); the
launcher passes it to the host's logger and to stderr even with logging off.

A standalone FMU also carries the compiled numba kernels
(``resources/numba_cache``); unless ``$RINGPACK_CACHE_DIR`` names another
cache, the solver uses that one.
"""
from __future__ import annotations

import importlib.util
import json
import os
import site
import sys

__all__ = ["activate", "ENV_VAR", "MANIFEST", "RUNTIME", "NUMBA_CACHE", "PYTHON_VERSION"]

#: Environment variable naming the Python environment to use in non-Python hosts.
ENV_VAR = "RINGPACK_FMU_PYTHON_ENV"
#: Build manifest written into the FMU's resources by ``twin build``.
MANIFEST = "fmu_build.json"
#: The bundled runtime of a standalone FMU, below the resources (a Python prefix).
RUNTIME = "python"
#: The compiled numba kernels of a standalone FMU, below the resources.
NUMBA_CACHE = "numba_cache"
#: The Python the FMUs are built for (pythonfmu's binary and the bundled runtime).
PYTHON_VERSION = (3, 11)
#: Modules the slaves need from the environment (each slave names its own).
REQUIRED = ("numpy", "numba")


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


def _add(prefix: str, resources: str | None) -> list[str]:
    """Put the site-packages of ``prefix`` in front of the interpreter's own; return what was added."""
    before = list(sys.path)
    for sitedir in _site_packages(prefix):
        site.addsitedir(sitedir)
    new = [p for p in sys.path if p not in before]
    for p in new:
        sys.path.remove(p)
    at = sys.path.index(resources) + 1 if resources in sys.path else 0
    sys.path[at:at] = new
    importlib.invalidate_caches()
    return new


def _what_is_needed(missing, modules, looked_in) -> str:
    here = f"CPython {sys.version.split()[0]} ({sys.prefix})"
    where = ", ".join(looked_in) or "no other environment"
    return (f"this FMU needs {', '.join(modules)} in a CPython {PYTHON_VERSION[0]}.{PYTHON_VERSION[1]} "
            f"environment; missing: {', '.join(missing)} (Python here: {here}; also looked in: {where}). "
            f"Set {ENV_VAR}=/path/to/a Python {PYTHON_VERSION[0]}.{PYTHON_VERSION[1]} environment with "
            f"them (e.g. the project's .venv after `make venv`), or use the standalone FMU "
            f"(`twin build --standalone`), which carries its own Python and packages")


def activate(resources: str | None = None, modules=REQUIRED) -> list[str]:
    """Make ``modules`` importable by putting an environment's site-packages first on ``sys.path``.

    Parameters
    ----------
    resources : str or None
        The FMU's resources directory (holds the build manifest and, standalone, the
        runtime); it stays first on ``sys.path`` so the bundled packages win.
    modules : sequence of str
        Modules that must be importable.

    Returns
    -------
    list of str
        ``sys.path`` entries added (empty if everything was importable already).

    Raises
    ------
    ImportError
        The interpreter is not CPython 3.11, or a module is missing after every
        candidate environment; the message says what the FMU needs.

    Notes
    -----
    An explicitly named environment (``$RINGPACK_FMU_PYTHON_ENV``) is always
    added; the bundled runtime and the recorded environment only when something
    is missing.  The added entries go in front of the interpreter's own
    site-packages, so that numpy, numba and llvmlite come from one consistent
    environment.
    """
    if sys.version_info[:2] != PYTHON_VERSION:
        raise ImportError(f"this FMU runs on CPython {PYTHON_VERSION[0]}.{PYTHON_VERSION[1]} only "
                          f"(pythonfmu's binary is built for it); this process runs Python "
                          f"{sys.version.split()[0]}: use a {PYTHON_VERSION[0]}.{PYTHON_VERSION[1]} host "
                          f"or a non-Python host")
    if resources:
        cache = os.path.join(resources, NUMBA_CACHE)
        if os.path.isdir(cache) and not os.environ.get("RINGPACK_CACHE_DIR"):
            os.environ["RINGPACK_CACHE_DIR"] = cache
    explicit = [e for e in os.environ.get(ENV_VAR, "").split(os.pathsep) if e]
    if not explicit and not _missing(modules):
        return []
    runtime = [os.path.join(resources, RUNTIME)] if resources else []
    runtime = [r for r in runtime if os.path.isdir(r)]
    added: list[str] = []
    looked_in: list[str] = []
    for k, prefix in enumerate(explicit + runtime + _recorded_environment(resources)):
        if k >= len(explicit) and not _missing(modules):
            break
        looked_in.append(prefix)
        added += _add(prefix, resources)
    missing = _missing(modules)
    if missing:
        raise ImportError(_what_is_needed(missing, modules, looked_in))
    return added
