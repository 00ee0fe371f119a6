"""Build time: make pythonfmu's Linux binary exit cleanly in non-Python hosts.

The crash
---------
pythonfmu 0.7.0's ``libpythonfmu-export.so`` keeps the embedded interpreter in
a namespace-scope ``std::shared_ptr<PyState> pyState`` and also resets it from
an ``__attribute__((destructor))`` function, ``onLibraryUnload`` ->
``finalizePythonInterpreter()`` (``pyState = nullptr``).  When the host
process exits without ``dlclose`` (ecos, most C++ hosts), glibc runs the
``__cxa_atexit`` destructors first -- ``~shared_ptr`` releases ``PyState``
(``Py_Finalize`` on its worker thread) and frees the control block but leaves
the pointer in place -- and ``_dl_fini`` runs ``onLibraryUnload`` after that,
which releases the freed control block a second time.  The use-after-free
corrupts the heap; with numpy/scipy loaded the next ``free`` (libgfortran's
unit buffers, from scipy's bundled ``libgfortran``) aborts the host:
``free(): corrupted unsorted chunks``, exit status 134/139.  Found with a
10-line C host under valgrind: "Invalid read of size 4 in
finalizePythonInterpreter ... inside a block of size 128 free'd by operator
delete ... in __run_exit_handlers".

The fix
-------
``finalizePythonInterpreter`` is made a no-op (``endbr64; ret``).  The static
``shared_ptr``'s own destructor still releases ``PyState`` exactly once, both
at ``dlclose`` (``__cxa_finalize``) and at process exit, so Python is
finalised once and nothing is freed twice.  Only the Linux x86-64 binary is
affected (on Windows ``DllMain(DLL_PROCESS_DETACH)`` runs before the static
destructors).  The patch is applied to the copy inside each FMU, after
checking the exact function prologue, so an unknown binary is refused rather
than patched blindly.
"""
from __future__ import annotations

import struct

__all__ = ["patch_export_library", "PatchError", "SYMBOL", "soname"]

SYMBOL = b"finalizePythonInterpreter"
_PROLOGUE = bytes.fromhex("f30f1efa55")      # endbr64; push %rbp  (pythonfmu 0.7.0, linux64)
_PATCHED = bytes.fromhex("f30f1efac3")       # endbr64; ret
_SHT_DYNSYM = 11
_SHT_DYNAMIC = 6
_DT_SONAME = 14
_PT_LOAD = 1


class PatchError(ValueError):
    """The binary is not the expected pythonfmu export library."""


def _sections(data: bytes) -> list[tuple]:
    """Section headers (``Elf64_Shdr`` tuples) of a little-endian ELF64 file."""
    if data[:4] != b"\x7fELF" or data[4] != 2 or data[5] != 1:
        raise PatchError("not a little-endian 64-bit ELF file")
    shoff, = struct.unpack_from("<Q", data, 0x28)
    shentsize, shnum = struct.unpack_from("<HH", data, 0x3A)
    return [struct.unpack_from("<IIQQQQIIQQ", data, shoff + i * shentsize) for i in range(shnum)]


def soname(data: bytes, default: str) -> str:
    """``DT_SONAME`` of a shared library (the name dependants ask for), else ``default``.

    Parameters
    ----------
    data : bytes
        Content of an ELF64 shared library.
    default : str
        Returned when the file has no SONAME or is not ELF64.
    """
    try:
        sections = _sections(data)
    except (PatchError, struct.error):
        return default
    for sh in sections:
        if sh[1] != _SHT_DYNAMIC:
            continue
        str_off = sections[sh[6]][4]
        for k in range(sh[5] // 16):
            tag, value = struct.unpack_from("<qQ", data, sh[4] + 16 * k)
            if tag == _DT_SONAME:
                return data[str_off + value:data.index(b"\0", str_off + value)].decode()
    return default


def _symbol_address(data: bytes, name: bytes) -> int:
    sections = _sections(data)
    for sh in sections:
        if sh[1] != _SHT_DYNSYM:
            continue
        strtab = sections[sh[6]]
        str_off = strtab[4]
        for k in range(sh[5] // sh[9]):
            st_name, _, _, _, st_value, _ = struct.unpack_from("<IBBHQQ", data, sh[4] + k * sh[9])
            end = data.index(b"\0", str_off + st_name)
            if data[str_off + st_name:end] == name and st_value:
                return st_value
    raise PatchError(f"symbol {name.decode()} not found")


def _file_offset(data: bytes, vaddr: int) -> int:
    phoff, = struct.unpack_from("<Q", data, 0x20)
    phentsize, phnum = struct.unpack_from("<HH", data, 0x36)
    for i in range(phnum):
        p_type, _, p_offset, p_vaddr, _, p_filesz, _, _ = struct.unpack_from(
            "<IIQQQQQQ", data, phoff + i * phentsize)
        if p_type == _PT_LOAD and p_vaddr <= vaddr < p_vaddr + p_filesz:
            return vaddr - p_vaddr + p_offset
    raise PatchError(f"address {vaddr:#x} is in no loadable segment")


def patch_export_library(data: bytes) -> bytes:
    """Return the pythonfmu Linux export library with ``finalizePythonInterpreter`` a no-op.

    Parameters
    ----------
    data : bytes
        Content of ``binaries/linux64/<modelIdentifier>.so`` as packed by pythonfmu.

    Returns
    -------
    bytes
        Patched content (unchanged if it was patched already).

    Raises
    ------
    PatchError
        Not an ELF64 file, symbol missing, or a prologue other than pythonfmu 0.7.0's.
    """
    offset = _file_offset(data, _symbol_address(data, SYMBOL))
    head = data[offset:offset + len(_PROLOGUE)]
    if head == _PATCHED:
        return data
    if head != _PROLOGUE:
        raise PatchError(f"{SYMBOL.decode()} starts with {head.hex()}, expected {_PROLOGUE.hex()} "
                         f"(pythonfmu 0.7.0); refusing to patch an unknown binary")
    return data[:offset] + _PATCHED + data[offset + len(_PATCHED):]
