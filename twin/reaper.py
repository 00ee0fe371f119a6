"""Waiting for a child process off the caller's clock."""
from __future__ import annotations

import threading

__all__ = ["reap", "reap_later"]


def reap(proc, timeout: float = 60.0) -> None:
    """Wait for ``proc`` (a multiprocessing Process) to exit; kill it if it has not after ``timeout`` [s]."""
    proc.join(timeout=timeout)
    if proc.is_alive():
        proc.kill()
        proc.join(timeout=5)


def reap_later(proc, name: str) -> None:
    """:func:`reap` in a daemon thread: a child that has done its work shuts down beside the caller."""
    threading.Thread(target=reap, args=(proc,), name=name, daemon=True).start()
