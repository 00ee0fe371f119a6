"""Where the compiled numba kernels are kept: the configured cache, or a writable fallback.

The configured cache (:func:`ringpack._jit.cache_dir`: ``$RINGPACK_CACHE_DIR``,
which a standalone FMU sets to its bundled ``resources/numba_cache``, else the
per-user cache) may not be writable: an FMU unpacked read-only, installed by
another user.  That is fine while its kernels serve this CPU, but numba must
write when they do not (another CPU, another numba), and it then failed with
a bare ``PermissionError``.  So, for one package digest:

1. the configured ``<root>/<digest>``, if it is writable (or can be created);
2. else the first writable of the per-user cache
   (``$XDG_CACHE_HOME/ringpack/numba``, ``~/.cache/ringpack/numba``) and a
   private directory in the temporary directory (``<tmp>/ringpack-numba-<uid>``,
   used only if this user owns it and nobody else may write to it, else a
   fresh ``mkdtemp``); the kernels of the configured cache are copied into it
   (the files it lacks, each atomically), so a read-only cache that serves
   still serves, and :attr:`CacheChoice.note` says what was done;
3. else the configured cache as it is, read-only: loading works, and
   :func:`unwritable_message` is what numba's first save raises, naming every
   path tried and ``RINGPACK_CACHE_DIR``.
"""
from __future__ import annotations

import errno
import os
import shutil
import stat
import tempfile
from dataclasses import dataclass

__all__ = ["CacheChoice", "choose_cache", "is_writable", "user_cache_root", "temporary_cache_root",
           "unwritable_message", "ENV_VAR"]

#: The environment variable that names the cache root.
ENV_VAR = "RINGPACK_CACHE_DIR"


@dataclass(frozen=True)
class CacheChoice:
    """The cache directory of one package digest.

    Parameters
    ----------
    path : str
        Directory numba reads and writes (``<root>/<digest>``).
    configured : str
        The configured ``<root>/<digest>``.
    writable : bool
        False only when nothing was writable (``path == configured``, read-only).
    tried : tuple of str
        Every directory tried, in order.
    note : str or None
        What was done when ``path`` is not the configured one (for the FMU log).
    """

    path: str
    configured: str
    writable: bool
    tried: tuple[str, ...]
    note: str | None = None


def is_writable(path: str) -> bool:
    """True if ``path`` exists or can be created, and a file can be created in it (numba's own test)."""
    try:
        os.makedirs(path, exist_ok=True)
        tempfile.TemporaryFile(dir=path).close()
        return True
    except OSError:
        return False


def user_cache_root() -> str | None:
    """``$XDG_CACHE_HOME/ringpack/numba`` or ``~/.cache/ringpack/numba``; None without a home. [path]"""
    base = os.environ.get("XDG_CACHE_HOME")
    if not base:
        home = os.path.expanduser("~")
        if home == "~" or not os.path.isabs(home):
            return None
        base = os.path.join(home, ".cache")
    return os.path.join(base, "ringpack", "numba")


def _private(path: str) -> bool:
    """``path`` is a real directory of this user that no one else may write to."""
    try:
        st = os.lstat(path)
    except OSError:
        return False
    return stat.S_ISDIR(st.st_mode) and st.st_uid == os.geteuid() and not st.st_mode & 0o022


def temporary_cache_root() -> str | None:
    """A private cache root in the temporary directory, or None if none can be made there. [path]

    ``<tmp>/ringpack-numba-<uid>`` (mode 0700) is reused across processes only if
    this user owns it and no one else may write to it (cached kernels are code);
    else a fresh ``mkdtemp`` for this process.
    """
    try:
        tmp = tempfile.gettempdir()
    except OSError:   # (FileNotFoundError: no usable temporary directory at all)
        return None
    shared = os.path.join(tmp, f"ringpack-numba-{os.geteuid()}")
    try:
        os.mkdir(shared, 0o700)
    except OSError as exc:
        if exc.errno != errno.EEXIST:
            shared = None
    if shared and _private(shared):
        return shared
    try:
        return tempfile.mkdtemp(prefix="ringpack-numba-")
    except OSError:
        return None


def _seed(source: str, target: str) -> int:
    """Copy the files of ``source`` that ``target`` lacks (each to a temporary name, then renamed). [-]"""
    copied = 0
    try:
        names = os.listdir(source)
    except OSError:
        return 0
    for name in names:
        src, dst = os.path.join(source, name), os.path.join(target, name)
        if os.path.exists(dst) or not os.path.isfile(src):
            continue
        partial = f"{dst}.{os.getpid()}.partial"
        try:
            shutil.copyfile(src, partial)
            os.replace(partial, dst)
            copied += 1
        except OSError:
            try:
                os.unlink(partial)
            except OSError:
                pass
    return copied


_NONE = {user_cache_root: "(no per-user cache: no home directory)",
         temporary_cache_root: "(no writable temporary directory)"}


def choose_cache(root: str, digest: str, fallbacks=None) -> CacheChoice:
    """The cache directory for ``digest``: the configured one under ``root``, or a writable fallback.

    Parameters
    ----------
    root : str
        The configured cache root (:func:`ringpack._jit.cache_dir`).
    digest : str
        Content digest of the package whose kernels are cached.
    fallbacks : sequence of str or None, optional
        Fallback roots in order (default: :func:`user_cache_root`, then
        :func:`temporary_cache_root`, each looked at only when needed).
    """
    configured = os.path.join(root, digest)
    if is_writable(configured):
        return CacheChoice(configured, configured, True, (configured,))
    tried = [configured]
    candidates = fallbacks if fallbacks is not None else (user_cache_root, temporary_cache_root)
    for candidate in candidates:
        other_root = candidate() if callable(candidate) else candidate
        if not other_root:
            tried.append(_NONE.get(candidate, "(a fallback that is not there)"))
            continue
        path = os.path.join(other_root, digest)
        if path in tried:
            continue
        tried.append(path)
        if is_writable(path):
            copied = _seed(configured, path)
            note = (f"the numba kernel cache {configured} is not writable (a read-only install?): using "
                    f"{path} instead" + (f", {copied} files of kernels copied from it" if copied else ""))
            return CacheChoice(path, configured, True, tuple(tried), note)
    return CacheChoice(configured, configured, False, tuple(tried))


def unwritable_message(choice: CacheChoice) -> str:
    """What to say when numba must compile and save kernels and no cache directory is writable."""
    return (f"the solver's numba kernels must be compiled for this machine (the cached ones do not fit it "
            f"or are missing), "
            f"but no cache directory is writable: tried {', '.join(choice.tried)}. Set {ENV_VAR} to a "
            f"writable directory (or make the home or temporary directory writable)")
