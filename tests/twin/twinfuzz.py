"""Seeded mutations of genuine files, for the twin's untrusted-input tests."""
from __future__ import annotations

import struct


def byte_mutants(data: bytes, rng, n: int):
    """``n`` mutants of ``data``, in turn: bit flips, a cut, a random 8-byte length anywhere, a random run."""
    for i in range(n):
        out = bytearray(data)
        kind = i % 4
        if kind == 0:
            for _ in range(int(rng.integers(1, 9))):
                pos = int(rng.integers(len(out)))
                out[pos] ^= 1 << int(rng.integers(8))
        elif kind == 1:
            out = out[:int(rng.integers(len(out)))]
        elif kind == 2:
            pos = int(rng.integers(len(out)))
            out[pos:pos + 8] = struct.pack("<Q", int(rng.integers(1 << 62)))
        else:
            pos = int(rng.integers(len(out)))
            out[pos:pos + 32] = rng.bytes(32)
        yield bytes(out)


def outcomes(path, contents, read, refusal) -> dict:
    """Write each of ``contents`` to ``path`` and ``read(path)``: {"read": n, "refused": n}.

    Only ``refusal`` (the reader's error type) counts as a refusal; any other
    exception escapes and fails the calling test.
    """
    counts = {"read": 0, "refused": 0}
    for content in contents:
        path.write_bytes(content)
        try:
            read(path)
            counts["read"] += 1
        except refusal:
            counts["refused"] += 1
    return counts
