"""Output files that are whole or absent: written under a temporary name, renamed when complete.

A CSV, PNG, layout or archive that fails half-way (a full disk, a folder that
vanished) must not stay behind looking like a result: :func:`atomic_output`
writes to ``.<name>.part`` beside the target and renames it over the target
only when the writer returned; on an error the partial file is removed and the
error goes on (an ``OSError`` names the target).
"""
from __future__ import annotations

import os
from contextlib import contextmanager
from pathlib import Path

__all__ = ["atomic_output"]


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
