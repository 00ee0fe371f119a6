"""Numba set-up shared by every compiled kernel of the solver.

``njit`` is ``numba.njit(cache=True, fastmath=False, nogil=True)`` with one
difference: compiled code is cached under a directory named by the *content*
hash of the package's sources, not by a file's path and modification time.  The FMUs
bundle this package and importers unpack it into a fresh temporary directory
(new path, new mtime) for every instance; numba's stock locators would then
recompile every time.  With the content-addressed locator the first call after
installation compiles once and every later process, FMU instance or copy of the
same source loads the cached machine code.

Cache directory: ``$RINGPACK_CACHE_DIR`` if set, else
``$XDG_CACHE_HOME/ringpack/numba`` (``~/.cache/ringpack/numba``). If that is not
writable, a writable fallback seeded with its kernels (:mod:`ringpack.kernel_cache`);
if nothing is writable, the configured cache read-only, and a kernel that must
be compiled and saved fails with a message naming every path tried.
"""
from __future__ import annotations

import hashlib
import os

import numba
from numba.core import caching

from .kernel_cache import CacheChoice, choose_cache, unwritable_message

__all__ = ["njit", "cache_dir", "cache_choice"]


def cache_dir() -> str:
    """Root directory of the content-addressed numba cache. [path]"""
    explicit = os.environ.get("RINGPACK_CACHE_DIR")
    if explicit:
        return explicit
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "ringpack", "numba")


_DIGESTS: dict[str, str] = {}
_CHOICES: dict[tuple[str, str], CacheChoice] = {}


def cache_choice(package_dir: str | None = None) -> CacheChoice:
    """The cache directory of a package's kernels (default: this package), chosen once per process.

    See :func:`ringpack.kernel_cache.choose_cache`; ``note`` says when a fallback is used.
    """
    digest = _package_digest(package_dir or os.path.dirname(os.path.abspath(__file__)))
    key = (cache_dir(), digest)
    choice = _CHOICES.get(key)
    if choice is None:
        choice = _CHOICES[key] = choose_cache(*key)
    return choice


def _package_digest(package_dir: str) -> str:
    """sha1 over every ``.py`` file of the package (sorted by name) and the numba version.

    Kernels inline functions of other modules, and numba's cache does not
    notice when a callee changes: keying on the whole package does.
    """
    digest = _DIGESTS.get(package_dir)
    if digest is None:
        h = hashlib.sha1(numba.__version__.encode())
        for name in sorted(os.listdir(package_dir)):
            if name.endswith(".py"):
                h.update(name.encode())
                with open(os.path.join(package_dir, name), "rb") as fh:
                    h.update(fh.read())
        digest = h.hexdigest()[:20]
        _DIGESTS[package_dir] = digest
    return digest


class _ContentHashLocator(caching._CacheLocator):
    """Cache locator keyed on the content hash of the whole ``ringpack`` package."""

    def __init__(self, py_func, py_file, digest, choice: CacheChoice):
        self._py_file = py_file
        self._lineno = py_func.__code__.co_firstlineno
        self._digest = digest
        self._choice = choice
        self._path = choice.path

    def get_cache_path(self):
        return self._path

    def ensure_cache_path(self):
        """numba's check before it saves a kernel; with no writable cache, say where it looked."""
        try:
            super().ensure_cache_path()
        except OSError as exc:
            raise PermissionError(exc.errno, unwritable_message(self._choice)) from exc

    def get_source_stamp(self):
        return self._digest

    def get_disambiguator(self):
        return str(self._lineno)

    @classmethod
    def from_function(cls, py_func, py_file):
        if not py_file or not os.path.isfile(py_file):
            return None
        if os.path.basename(os.path.dirname(os.path.abspath(py_file))) != "ringpack":
            return None  # only this package's kernels use the content-addressed cache
        package_dir = os.path.dirname(os.path.abspath(py_file))
        return cls(py_func, py_file, _package_digest(package_dir), cache_choice(package_dir))


if _ContentHashLocator not in caching.CacheImpl._locator_classes:
    caching.CacheImpl._locator_classes.insert(0, _ContentHashLocator)


def njit(*args, **kwargs):
    """``numba.njit`` with ``cache=True`` and ``nogil=True`` by default."""
    kwargs.setdefault("cache", True)
    kwargs.setdefault("nogil", True)
    kwargs.setdefault("error_model", "numpy")
    if args and callable(args[0]) and len(args) == 1 and not kwargs.get("_sig"):
        return numba.njit(**kwargs)(args[0])
    return numba.njit(*args, **kwargs)
