"""Files in and out: every input read with its limits, every output whole or absent.

Reading (the rule of :mod:`ringpack.filelimits`, one for every file the
project reads): a file is opened without blocking, its type and size are
checked on the open descriptor before anything is read (a regular file, at
most the documented limit: ``/dev/zero``, a FIFO or a 200 MB "model file" is
one line, never a hang or a large allocation), then read with a bounded read,
or streamed in pieces where it may be large (:func:`sha256_of`). An archive
(an FMU, an SSP) is checked before any entry is read (:func:`open_archive`):
the entry count the end record declares, every name (no absolute path, no
``..``, no link, none twice), each entry's declared size and compression
ratio, and their total; an entry is then read with :func:`read_entry`, which
stops at its limit (zipfile itself never gives more than the declared size).

Writing: a CSV, PNG, layout or archive that fails half-way (a full disk, a
folder that vanished) must not stay behind looking like a result:
:func:`atomic_output` writes to ``.<name>.part`` beside the target and renames
it over the target only when the writer returned; on an error the partial file
is removed and the error goes on (an ``OSError`` names the target).
"""
from __future__ import annotations

import hashlib
import os
import re
import stat
import zipfile
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from ringpack.filelimits import open_regular, read_bytes, read_text

__all__ = ["atomic_output", "open_regular", "read_bytes", "read_text", "sha256_of", "ArchiveLimits",
           "FMU_LIMITS", "open_archive", "read_entry", "bad_entry_name", "writable_folder_problem"]

_PIECE = 1 << 20     # streaming read [bytes]


def sha256_of(path: str | Path, limit: int) -> str:
    """sha256 of a regular file of at most ``limit`` bytes, read in 1 MiB pieces (errors as :func:`open_regular`)."""
    h = hashlib.sha256()
    n = 0
    with open_regular(path, limit) as fh:
        while piece := fh.read(_PIECE):
            n += len(piece)
            if n > limit:
                raise ValueError(f"larger than the limit of {limit} bytes")
            h.update(piece)
    return h.hexdigest()


@dataclass(frozen=True)
class ArchiveLimits:
    """What reading one zip archive may cost.

    Parameters
    ----------
    file_bytes : int
        The archive file. [bytes]
    entries : int
        Entries (the end record's count, checked before the directory is read). [-]
    entry_bytes : int
        Declared uncompressed size of one entry. [bytes]
    total_bytes : int
        Declared uncompressed size of all entries together. [bytes]
    ratio : int
        Largest uncompressed / compressed size of one entry (deflate reaches ~1030). [-]
    text_bytes : int
        An entry read into memory (``modelDescription.xml``, JSON). [bytes]
    """

    file_bytes: int
    entries: int
    entry_bytes: int
    total_bytes: int
    ratio: int
    text_bytes: int


#: An FMU: the standalone build (its own CPython and packages) is ~ 10,000 entries and ~ 300 MiB
#: uncompressed; the project's modelDescription.xml files are below 1 MiB.
FMU_LIMITS = ArchiveLimits(file_bytes=2 << 30, entries=50_000, entry_bytes=1 << 30, total_bytes=4 << 30,
                           ratio=1000, text_bytes=16 << 20)


def bad_entry_name(name: str) -> str | None:
    """Why an entry name (or a path inside an archive) is not a plain relative path inside it; None if it is."""
    parts = re.split(r"[/\\]", name)
    if not name or "\0" in name:
        return "is empty or holds a NUL character"
    if name.startswith(("/", "\\")) or re.match(r"^[A-Za-z]:", name):
        return "is an absolute path"
    if ".." in parts:
        return "climbs out with '..'"
    if re.match(r"^[A-Za-z][A-Za-z0-9+.-]*:", name):
        return "is a URI, not a path inside the archive"
    return None


def _check_entries(infos: list[zipfile.ZipInfo], limits: ArchiveLimits) -> None:
    seen, total = set(), 0
    for info in infos:
        why = bad_entry_name(info.filename)
        if why is None and stat.S_ISLNK(info.external_attr >> 16):
            why = "is a symbolic link"
        if why is None and info.filename in seen:
            why = "appears twice"
        if why is None and info.file_size > limits.entry_bytes:
            why = f"declares {info.file_size} bytes uncompressed, more than the limit of {limits.entry_bytes}"
        if why is None and info.file_size > limits.ratio * max(info.compress_size, 1):
            why = f"expands {info.file_size // max(info.compress_size, 1)}-fold (a zip bomb?)"
        if why:
            raise ValueError(f"entry {info.filename[:200]!r} {why}")
        seen.add(info.filename)
        total += info.file_size
    if total > limits.total_bytes:
        raise ValueError(f"the entries declare {total} bytes uncompressed, more than the limit of "
                         f"{limits.total_bytes}")


@contextmanager
def open_archive(path: str | Path, limits: ArchiveLimits):
    """Yield the checked ``zipfile.ZipFile`` of ``path`` (see the module docstring).

    Raises
    ------
    OSError
        Missing or unreadable.
    ValueError
        Not a regular file, too large, not a zip archive, or an entry over a limit
        (the message names the entry and the limit).
    """
    with open_regular(path, limits.file_bytes) as fh:
        try:
            end = zipfile._EndRecData(fh)       # the end record, before the directory is parsed
        except OSError:
            end = None
        if end is None:
            raise ValueError("not a zip archive")
        if end[zipfile._ECD_ENTRIES_TOTAL] > limits.entries:
            raise ValueError(f"{end[zipfile._ECD_ENTRIES_TOTAL]} entries, more than the limit of {limits.entries}")
        try:
            zf = zipfile.ZipFile(fh)
        except (zipfile.BadZipFile, zipfile.LargeZipFile, ValueError, EOFError) as exc:
            raise ValueError(f"not a readable zip archive ({str(exc)[:200]})") from None
        with zf:
            infos = zf.infolist()
            if len(infos) > limits.entries:
                raise ValueError(f"{len(infos)} entries, more than the limit of {limits.entries}")
            _check_entries(infos, limits)
            yield zf


def read_entry(zf: zipfile.ZipFile, name: str, limit: int) -> bytes:
    """The content of entry ``name``, at most ``limit`` bytes (``KeyError`` if there is no such entry).

    Raises ``ValueError`` for a larger entry (also one that lies about its size) or a damaged one.
    """
    try:
        with zf.open(name) as fh:
            data = fh.read(limit + 1)
    except KeyError:
        raise
    except Exception as exc:   # BadZipFile, a CRC or zlib error of a damaged entry
        raise ValueError(f"entry {name!r} cannot be read ({type(exc).__name__}: {str(exc)[:200]})") from None
    if len(data) > limit:
        raise ValueError(f"entry {name!r} is larger than the limit of {limit} bytes")
    return data


def writable_folder_problem(folder: str | Path) -> str:
    """Why files cannot be created in ``folder`` (created on demand): "" if they can.

    The nearest existing folder must be a folder and writable; nothing is created.
    """
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        return f"{folder} is not a folder"
    near = folder
    while not near.exists() and near != near.parent:
        near = near.parent
    if not near.is_dir():
        return f"{near} is not a folder"
    if not os.access(near, os.W_OK | os.X_OK):
        return f"{near} is not writable"
    return ""


@contextmanager
def atomic_output(path: str | Path):
    """Yield a temporary path beside ``path``; rename it to ``path`` when the block ends without error."""
    path = Path(path)
    part = path.with_name(f".{path.name}.part")
    try:
        yield part
        os.replace(part, path)
    except OSError as exc:
        _remove(part)
        if exc.filename is None or str(exc.filename) == str(part):
            raise OSError(exc.errno, exc.strerror, str(path)) from None
        raise
    except BaseException:
        _remove(part)
        raise


def _remove(part: Path) -> None:
    try:
        part.unlink(missing_ok=True)
    except OSError:     # its folder is not there either
        pass
