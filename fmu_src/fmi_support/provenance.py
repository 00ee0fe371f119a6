"""One copy of each bundled package per process: refuse an FMU whose copy differs from the running one.

Every FMU bundles its slave module and the project's packages it imports
(:data:`PROJECT_PACKAGES`) in its ``resources``.  Python keeps
one module per name in a process (``sys.modules``), and pythonfmu imports the
slave module by name, so the second of two FMUs loaded in one process (an SSP
comparing two solver versions, a tool that keeps FMUs loaded) runs the code of
the first.  That is harmless when the two copies are the same sources (two
instances, two unpackings, RingPack next to Engine from one build) and wrong
when they are not; then :func:`foreign_code` names the difference and the FMU
refuses to instantiate.

The comparison is by content (sha256 over every ``.py`` file below a package,
by relative path), not by path: importers unpack every instance elsewhere, and
many delete an instance's directory when it is freed -- so the digest of the
running copy is taken while it is there (when the FMU that loaded it is
instantiated) and kept for the process.
"""
from __future__ import annotations

import hashlib
import os
import sys

__all__ = ["foreign_code", "tree_digest", "PROJECT_PACKAGES"]

#: The project's packages an FMU may bundle (third-party ones, pythonfmu included, come from the
#: environment or the standalone runtime and are not compared).
PROJECT_PACKAGES = ("fmi_support", "ringpack", "enginemodel")

_DIGESTS: dict[str, str] = {}
_RUNNING: dict[tuple[str, str], str] = {}   # (module name, where it was loaded from) -> digest


def tree_digest(path: str) -> str:
    """sha256 of a module file, or of every ``.py`` file below a package directory (relative path and content).

    Parameters
    ----------
    path : str
        A ``.py`` file or a package directory.
    """
    path = os.path.realpath(path)
    digest = _DIGESTS.get(path)
    if digest is None:
        h = hashlib.sha256()
        if os.path.isfile(path):
            files = [(os.path.basename(path), path)]
        else:
            files = sorted((os.path.relpath(os.path.join(d, f), path), os.path.join(d, f))
                           for d, dirs, names in os.walk(path) for f in names
                           if f.endswith(".py") and "__pycache__" not in d)
        for rel, full in files:
            with open(full, "rb") as fh:
                h.update(rel.encode() + b"\0" + fh.read() + b"\0")
        digest = _DIGESTS[path] = h.hexdigest()
    return digest


def _loaded_from(name: str) -> str | None:
    """Where the module ``name`` that this process runs was loaded from (package directory or file)."""
    module = sys.modules.get(name)
    file = getattr(module, "__file__", None)
    if not file:
        return None
    return os.path.dirname(file) if os.path.basename(file) == "__init__.py" else file


def foreign_code(resources: str, slave_module: str) -> str | None:
    """Why this FMU cannot run in this process (a message), or None.

    Parameters
    ----------
    resources : str
        The FMU's resources directory.
    slave_module : str
        Name of the slave module pythonfmu imported for it (``ringpack_fmu``).

    Returns
    -------
    str or None
        For the first bundled package (or the slave module) that this process
        already runs from a copy with other content: both paths, and what to do.
    """
    bundled = [(slave_module, os.path.join(resources, slave_module + ".py"))]
    bundled += [(name, os.path.join(resources, name)) for name in PROJECT_PACKAGES
                if os.path.isfile(os.path.join(resources, name, "__init__.py"))]
    for name, own in bundled:
        loaded = _loaded_from(name)
        if loaded is None or not os.path.exists(own):
            continue
        running = _RUNNING.get((name, loaded))
        if running is None and os.path.exists(loaded):
            running = _RUNNING[(name, loaded)] = tree_digest(loaded)
        if running is None or os.path.realpath(loaded) == os.path.realpath(own):
            continue   # (the running copy is gone and was never seen: nothing to compare with)
        if running != tree_digest(own):
            return (f"this process already runs '{name}' from {loaded}, whose sources differ from this FMU's "
                    f"copy {own} (another build): Python runs one copy of a module per process, so this "
                    f"FMU would run the other build's code. Load FMUs of different builds in separate "
                    f"processes (e.g. one importer process per FMU), or rebuild them from the same sources")
    return None
