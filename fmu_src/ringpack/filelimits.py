"""Reading the files a model names: size limits, regular files only, TOML that cannot recurse away.

Model files come from users and from other people (they travel with
scenarios and bug reports); an FMU reads one when its ``model_file``
parameter is set. So every file is read with an explicit size limit, only if
it is a regular file (``/dev/zero`` or a FIFO would never end), and TOML
nesting too deep for the parser is an error like any other syntax error.

The rule, one for every file the project reads (the twin's
:mod:`twin.files` builds its streaming and archive reads on
:func:`open_regular`): open without blocking (a FIFO must not wait for a
writer), check type and size on the open descriptor (not on the name, which
may change in between), then read at most ``limit + 1`` bytes.
"""
from __future__ import annotations

import os
import stat
import tomllib

from ringpack.errors import ModelFileError

__all__ = ["MAX_MODEL_BYTES", "MAX_PROFILE_BYTES", "MAX_STATE_BYTES", "open_regular", "read_bytes", "read_text",
           "parse_toml"]

#: Largest model file (TOML) read. [bytes]
MAX_MODEL_BYTES = 1 << 20
#: Largest profile table (two columns, x and height) read. [bytes]
MAX_PROFILE_BYTES = 4 << 20
#: Largest saved solver state read (a warm start, ``PackSimulator.warm_start``). [bytes]
MAX_STATE_BYTES = 16 << 20


_KINDS = ((stat.S_ISDIR, "a directory"), (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
          (stat.S_ISFIFO, "a FIFO"), (stat.S_ISSOCK, "a socket"))


def open_regular(path: str | os.PathLike, limit: int):
    """A binary file object of ``path``, if it is a regular file of at most ``limit`` bytes.

    Type and size are checked on the open descriptor (``fstat``); the caller
    still reads at most ``limit + 1`` bytes (a file may grow after the check).

    Raises
    ------
    OSError
        Missing or unreadable (``FileNotFoundError`` when missing).
    ValueError
        ``not a regular file (a FIFO)`` (a device, FIFO, socket or directory), or
        ``M bytes, larger than the limit of N bytes``.
    """
    # non-blocking open: a FIFO must not wait for a writer before it is refused
    fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            kind = next((name for test, name in _KINDS if test(st.st_mode)), "not a file")
            raise ValueError(f"not a regular file ({kind})")
        if st.st_size > limit:
            raise ValueError(f"{st.st_size} bytes, larger than the limit of {limit} bytes")
    except BaseException:
        os.close(fd)
        raise
    return open(fd, "rb")


def read_bytes(path: str | os.PathLike, limit: int) -> bytes:
    """The content of a regular file of at most ``limit`` bytes (errors as :func:`open_regular`)."""
    with open_regular(path, limit) as fh:
        data = fh.read(limit + 1)
    if len(data) > limit:
        raise ValueError(f"larger than the limit of {limit} bytes")
    return data


def read_text(path: str | os.PathLike, limit: int) -> str:
    """The UTF-8 text of a regular file of at most ``limit`` bytes.

    Raises
    ------
    OSError
        Missing or unreadable (``FileNotFoundError`` when missing).
    ValueError
        Not a regular file, larger than ``limit``, or not UTF-8 (the message says which).
    """
    data = read_bytes(path, limit)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ValueError(f"not UTF-8 text ({exc.reason} at byte {exc.start})") from None


def parse_toml(text: str, where: str) -> dict:
    """``tomllib.loads(text)``; any syntax error, also nesting too deep, as :class:`ModelFileError`."""
    try:
        return tomllib.loads(text)
    except ValueError as exc:   # TOMLDecodeError, or an integer of more than 4300 digits
        raise ModelFileError(f"{where}: not valid TOML: {str(exc)[:300]}") from None
    except RecursionError:
        raise ModelFileError(f"{where}: not valid TOML: arrays or tables nested too deeply") from None
