"""Crafted FMU archives: honest zip bombs (built in a second, a few MB on disk) and entries that climb out."""
from __future__ import annotations

import functools
import shutil
import struct
import zipfile
import zlib
from pathlib import Path

_MIB = 1 << 20


@functools.lru_cache(maxsize=None)
def _zeros(size: int) -> tuple[bytes, int]:
    """(raw deflate stream of ``size`` zero bytes, its CRC-32): one compressed MiB repeated (a full flush
    between them makes every MiB's block the same bytes), ~1030-fold."""
    c = zlib.compressobj(9, zlib.DEFLATED, -15)
    block = bytes(_MIB)
    piece = c.compress(block) + c.flush(zlib.Z_FULL_FLUSH)
    crc = 0
    for _ in range(size // _MIB):
        crc = zlib.crc32(block, crc)
    return piece * (size // _MIB) + c.flush(), crc


def add_zeros_entry(path: Path, name: str, size: int) -> None:
    """Add (or replace) entry ``name`` of ``path``: ``size`` zero bytes, deflated, with a true header and CRC."""
    data, crc = _zeros(size)
    keep = None
    with zipfile.ZipFile(path) as zf:
        if name in zf.namelist():
            keep = [(i, zf.read(i)) for i in zf.infolist() if i.filename != name]
    if keep is not None:
        with zipfile.ZipFile(path, "w") as zf:
            for info, content in keep:
                zf.writestr(info, content)
    with zipfile.ZipFile(path, "a") as zf:
        info = zipfile.ZipInfo(name)
        info.compress_type = zipfile.ZIP_STORED        # the deflate stream is written as it is ...
        zf.writestr(info, data)
        info.compress_type = zipfile.ZIP_DEFLATED      # ... and declared as what it is
        info.file_size, info.CRC = size, crc
        offset = info.header_offset
    with open(path, "r+b") as fh:                     # the local header says the same
        fh.seek(offset + 8)
        fh.write(struct.pack("<H", zipfile.ZIP_DEFLATED))
        fh.seek(offset + 14)
        fh.write(struct.pack("<III", crc, len(data), size))


def crafted_fmus(fmu_dir: Path, out: Path, kind: str) -> Path:
    """A copy of the built FMUs in ``out`` with RingPack.fmu made into ``kind``:

    ``bomb`` (its modelDescription.xml expands to 2 GiB), ``big_resource`` (a 2 GiB file under
    resources/model/), ``climb`` (an entry ``../../evil.txt``).
    """
    out.mkdir(parents=True, exist_ok=True)
    for fmu in Path(fmu_dir).glob("*.fmu"):
        shutil.copy(fmu, out / fmu.name)
    target = out / "RingPack.fmu"
    if kind == "bomb":
        add_zeros_entry(target, "modelDescription.xml", 2 << 30)
    elif kind == "big_resource":
        add_zeros_entry(target, "resources/model/big.bin", 2 << 30)
    elif kind == "climb":
        with zipfile.ZipFile(target, "a") as zf:
            zf.writestr("../../evil.txt", b"x")
    else:
        raise ValueError(kind)
    return out
