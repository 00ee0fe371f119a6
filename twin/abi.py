"""Which glibc and libstdc++ an FMU needs: the symbol versions its Linux binaries require.

Every ELF shared library or executable in the FMU (``binaries/linux64`` and, in
a standalone FMU, the bundled runtime below ``resources/python``) lists in its
``.gnu.version_r`` section the versions it needs of each library it links
(``libc.so.6: GLIBC_2.35``, ``libstdc++.so.6: GLIBCXX_3.4.30``, ...).  The
machine must provide the newest one of each library that the FMU does not
bundle itself (a bundled library's needs count, the versions it defines are
met inside the FMU).  :func:`abi_baseline` reads that from the zip, without
``readelf`` (the ELF64 layout: System V ABI and the LSB "Symbol Versioning"
chapter).

Only little-endian ELF64 files are read (the ``linux64`` platform).
"""
from __future__ import annotations

import re
import struct
import zipfile
from dataclasses import dataclass, field

__all__ = ["AbiNeed", "AbiBaseline", "required_versions", "abi_baseline", "describe_baseline"]

_SHT_GNU_VERNEED = 0x6FFFFFFE
_SHT_DYNAMIC = 6
_DT_SONAME = 14
#: libstdc++ symbol version -> the GCC release that introduced it (libstdc++ manual, ABI policy).
GLIBCXX_GCC = {"GLIBCXX_3.4.29": "GCC 11", "GLIBCXX_3.4.30": "GCC 12", "GLIBCXX_3.4.31": "GCC 13"}
#: soname -> (the component the machine provides, the prefix of its versions)
_LIBRARIES = {**{name: ("glibc", "GLIBC_") for name in (
    "libc.so.6", "libm.so.6", "libpthread.so.0", "libdl.so.2", "librt.so.1", "libutil.so.1", "libresolv.so.2",
    "ld-linux-x86-64.so.2")}, "libstdc++.so.6": ("libstdc++", "GLIBCXX_"), "libgcc_s.so.1": ("libgcc_s", "GCC_")}
_COMPONENTS = ("glibc", "libstdc++", "libgcc_s")


@dataclass(frozen=True)
class AbiNeed:
    """The newest version of one system component (glibc, libstdc++, libgcc_s) an FMU needs.

    Parameters
    ----------
    component : str
        ``glibc`` (libc, libm, libpthread, ...), ``libstdc++`` or ``libgcc_s``.
    version : str
        Newest version needed (``GLIBC_2.35``).
    library : str
        The soname it is needed from (``libm.so.6``).
    needed_by : str
        A member of the FMU that needs it.
    """

    component: str
    version: str
    library: str
    needed_by: str


@dataclass(frozen=True)
class AbiBaseline:
    """What a machine must provide to run an FMU's binaries."""

    needs: tuple[AbiNeed, ...]
    binaries: int = 0
    bundled: frozenset = field(default_factory=frozenset)

    def need(self, component: str) -> AbiNeed | None:
        """The need for one component (``glibc``, ``libstdc++``, ``libgcc_s``), or None."""
        return next((n for n in self.needs if n.component == component), None)


def _sections(data: bytes):
    shoff, = struct.unpack_from("<Q", data, 0x28)
    shentsize, shnum = struct.unpack_from("<HH", data, 0x3A)
    return [struct.unpack_from("<IIQQQQIIQQ", data, shoff + i * shentsize) for i in range(shnum)]


def _string(data: bytes, offset: int) -> str:
    return data[offset:data.index(b"\0", offset)].decode("ascii", "replace")


def required_versions(data: bytes) -> tuple[str | None, dict[str, set[str]]]:
    """The soname of an ELF64 file and the versions it needs, by library.

    Parameters
    ----------
    data : bytes
        The file's content.

    Returns
    -------
    soname : str or None
    needs : dict
        Library soname -> set of version names (``{"libc.so.6": {"GLIBC_2.14", ...}}``);
        empty for a file that is not a little-endian ELF64 file or has no version needs.
    """
    if data[:4] != b"\x7fELF" or data[4] != 2 or data[5] != 1:
        return None, {}
    needs: dict[str, set[str]] = {}
    soname = None
    try:
        sections = _sections(data)
        for sh in sections:
            strtab = sections[sh[6]][4] if sh[6] < len(sections) else 0
            if sh[1] == _SHT_DYNAMIC:
                for k in range(sh[5] // 16):
                    tag, value = struct.unpack_from("<qQ", data, sh[4] + 16 * k)
                    if tag == _DT_SONAME:
                        soname = _string(data, strtab + value)
            if sh[1] != _SHT_GNU_VERNEED:
                continue
            entry = sh[4]
            for _ in range(sh[9] or 1 << 16):      # sh_info: the number of entries
                _, count, file, aux, next_entry = struct.unpack_from("<HHIII", data, entry)
                names = needs.setdefault(_string(data, strtab + file), set())
                at = entry + aux
                for _ in range(count):
                    _, _, _, name, next_aux = struct.unpack_from("<IHHII", data, at)
                    names.add(_string(data, strtab + name))
                    at += next_aux
                if not next_entry:
                    break
                entry += next_entry
    except (struct.error, ValueError, IndexError):
        return soname, needs
    return soname, needs


def _version_key(version: str) -> tuple:
    return tuple(int(n) for n in re.findall(r"\d+", version.split("_", 1)[-1]))


def abi_baseline(fmu) -> AbiBaseline:
    """The newest glibc, libstdc++ and libgcc_s versions the FMU's ELF files need from the machine.

    Parameters
    ----------
    fmu : path-like or zipfile.ZipFile
        The ``.fmu`` file.

    Notes
    -----
    Libraries the FMU bundles (by soname or file name) are left out: what they
    define is met inside the FMU, what they need is counted.
    """
    own = fmu if isinstance(fmu, zipfile.ZipFile) else zipfile.ZipFile(fmu)
    try:
        found: list[tuple[str, dict[str, set[str]]]] = []
        bundled = set()
        for info in own.infolist():
            if info.is_dir() or not info.filename.startswith(("binaries/linux64/", "resources/")):
                continue
            with own.open(info) as fh:
                if fh.read(4) != b"\x7fELF":
                    continue
            soname, needs = required_versions(own.read(info))
            bundled.add(info.filename.rsplit("/", 1)[-1])
            if soname:
                bundled.add(soname)
            found.append((info.filename, needs))
    finally:
        if own is not fmu:
            own.close()
    newest: dict[str, AbiNeed] = {}
    for member, needs in sorted(found):
        for library, versions in needs.items():
            if library not in _LIBRARIES or library in bundled:
                continue
            component, prefix = _LIBRARIES[library]
            for version in versions:
                if not version.startswith(prefix):
                    continue
                best = newest.get(component)
                if best is None or _version_key(version) > _version_key(best.version):
                    newest[component] = AbiNeed(component, version, library, member)
    return AbiBaseline(tuple(sorted(newest.values(), key=lambda n: _COMPONENTS.index(n.component))),
                       len(found), frozenset(bundled))


def describe_baseline(baseline: AbiBaseline) -> str:
    """One line: ``glibc >= 2.35 (GLIBC_2.35, needed by ...), libstdc++ >= GLIBCXX_3.4.30 (GCC 12, ...)``."""
    parts = []
    for need in baseline.needs:
        by = f"{need.library} {need.version}, needed by {need.needed_by}"
        if need.component == "glibc":
            parts.append(f"glibc >= {need.version.split('_', 1)[1]} ({by})")
        elif need.component == "libstdc++":
            gcc = GLIBCXX_GCC.get(need.version)
            parts.append(f"libstdc++ {'of ' + gcc + ' or newer' if gcc else 'with ' + need.version} ({by})")
    return "; ".join(parts) if parts else f"no versioned glibc/libstdc++ needs in {baseline.binaries} ELF files"
