"""The Linux baseline twin check reports (twin.abi) agrees with readelf, lean and standalone.

``readelf -V`` (binutils) is the independent reference: for every ELF file in
the FMU the newest GLIBC_ and GLIBCXX_ versions in its version-needs section;
the FMU's baseline must be the newest of them (nothing the FMU bundles defines
glibc or libstdc++).  ``twin check --fmus X.fmu`` prints it.
"""
from __future__ import annotations

import re
import shutil
import subprocess
import sys
import zipfile

import pytest

from twin.abi import abi_baseline, required_versions


def _readelf_needs(path) -> set[str]:
    out = subprocess.run(["readelf", "-V", "-W", str(path)], capture_output=True, text=True, check=True).stdout
    needs = out.split(".gnu.version_r", 1)[1] if ".gnu.version_r" in out else ""
    return set(re.findall(r"Name: ((?:GLIBC|GLIBCXX|CXXABI|GCC)_[0-9.]+)", needs))


def _key(version: str) -> tuple:
    return tuple(int(n) for n in re.findall(r"\d+", version.split("_", 1)[1]))


@pytest.fixture(scope="module")
def readelf():
    if shutil.which("readelf") is None:
        pytest.skip("readelf (binutils) is not installed")


@pytest.mark.parametrize("kind", ["lean", "standalone"])
def test_baseline_is_the_newest_version_readelf_finds(readelf, request, tmp_path, kind):
    fmu = request.getfixturevalue("fmus" if kind == "lean" else "standalone_fmus")["RingPack"]
    newest = {"GLIBC": "GLIBC_2.0", "GLIBCXX": "GLIBCXX_3.4"}
    with zipfile.ZipFile(fmu) as zf:
        for name in zf.namelist():
            if name.endswith("/") or not name.startswith(("binaries/linux64/", "resources/")):
                continue
            data = zf.read(name)
            if data[:4] != b"\x7fELF":
                continue
            member = tmp_path / "member"
            member.write_bytes(data)
            found = _readelf_needs(member)
            ours = set().union(*required_versions(data)[1].values())
            assert {v for v in found if v.startswith(("GLIBC_", "GLIBCXX_"))} == \
                {v for v in ours if v.startswith(("GLIBC_", "GLIBCXX_"))}, name
            for version in found:
                prefix = version.split("_", 1)[0]
                if prefix in newest and _key(version) > _key(newest[prefix]):
                    newest[prefix] = version
    baseline = abi_baseline(fmu)
    assert baseline.need("glibc").version == newest["GLIBC"]
    assert baseline.need("libstdc++").version == newest["GLIBCXX"]


def test_twin_check_reports_the_baseline_of_one_fmu(fmus):
    proc = subprocess.run([sys.executable, "-m", "twin", "check", "--fmus", str(fmus["RingPack"])],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    line = next(x for x in proc.stdout.splitlines() if x.startswith("RingPack.fmu needs on Linux: "))
    assert re.search(r"glibc >= 2\.\d+ \(libc\.so\.6 GLIBC_2\.\d+, needed by binaries/linux64/", line), line
    assert "libstdc++.so.6 GLIBCXX_3.4." in line, line
    assert "twin check: 1 FMU(s), 0 error(s)" in proc.stdout
