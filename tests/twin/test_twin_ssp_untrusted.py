"""SSP archives read back are untrusted: entry names, links, bombs, DTDs, component sources, fuzz.

``read_ssp`` checks an archive before anything unpacks it (libcosim does,
in :func:`twin.ssp.run_libcosim`): an entry that is absolute, climbs out with
``..``, is a symbolic link or appears twice, too many entries or a zip bomb,
an SSD with a DTD, or a component whose source is not an entry of the archive
are refused with a ``ScenarioError`` naming the entry; nothing is ever
written. Seeded mutations of a genuine archive are read or refused, nothing else.
"""
from __future__ import annotations

import stat
import zipfile

import numpy as np
import pytest

from twinfakes import fake_descriptions
from twinfuzz import byte_mutants, outcomes
from twinscenarios import DEFAULT
from twin.errors import ScenarioError
from twin.scenario import load_scenario
from twin.ssp import SSP_LIMITS, read_ssp, ssd_xml
from twin.system import resolve


@pytest.fixture(scope="module")
def ssd(tmp_path_factory):
    system = resolve(load_scenario(DEFAULT), fake_descriptions(tmp_path_factory.mktemp("md")))
    return ssd_xml(system, step_ns=2_500_000, stop_s=1.0)


def _archive(path, entries):
    """A zip of ``{name: bytes or ZipInfo-with-bytes}``."""
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for name, data in entries.items():
            if isinstance(data, tuple):
                info, data = data
                zf.writestr(info, data)
            else:
                zf.writestr(name, data)
    return path


def _genuine(ssd):
    fmu = b"PK-not-really-an-fmu" * 100
    return {"SystemStructure.ssd": ssd, "resources/Engine.fmu": fmu, "resources/Lubricator.fmu": fmu,
            "resources/RingPack.fmu": fmu, "resources/twin_load_profile.json": '{"initial": 0.75}'}


def test_a_genuine_archive_reads_back(tmp_path, ssd):
    archive = read_ssp(_archive(tmp_path / "twin.ssp", _genuine(ssd)))
    assert archive.components == {n: f"resources/{n}.fmu" for n in ("Engine", "Lubricator", "RingPack")}
    assert archive.load_profile == {"initial": 0.75} and "SystemStructure.ssd" in archive.entries


def _link(name, target):
    info = zipfile.ZipInfo(name)
    info.external_attr = (stat.S_IFLNK | 0o777) << 16
    return info, target


@pytest.mark.parametrize("name,data,words", [
    ("../evil.fmu", b"x", "climbs out"),
    ("resources/../../evil.fmu", b"x", "climbs out"),
    ("/etc/cron.d/evil", b"x", "absolute path"),
    ("\\\\server\\share\\evil", b"x", "absolute path"),
    ("C:\\Windows\\evil.dll", b"x", "absolute path"),
    ("resources\\..\\..\\evil", b"x", "climbs out"),
    ("resources/link", _link("resources/link", b"/etc/passwd"), "symbolic link"),
])
def test_entries_that_would_land_outside_are_refused(tmp_path, ssd, name, data, words):
    entries = {**_genuine(ssd), name: data}
    with pytest.raises(ScenarioError, match=words) as info:
        read_ssp(_archive(tmp_path / "bad.ssp", entries))
    assert repr(name) in str(info.value)          # the message names the entry


def test_duplicate_entries_are_refused(tmp_path, ssd):
    path = _archive(tmp_path / "dup.ssp", _genuine(ssd))
    with zipfile.ZipFile(path, "a") as zf, pytest.warns(UserWarning):
        zf.writestr("resources/RingPack.fmu", b"another")
    with pytest.raises(ScenarioError, match="appears twice"):
        read_ssp(path)


def test_too_many_entries_and_zip_bombs_are_refused(tmp_path, ssd):
    many = {**_genuine(ssd), **{f"resources/f{i}": b"" for i in range(SSP_LIMITS.entries)}}
    with pytest.raises(ScenarioError, match="more than the limit of 1000"):
        read_ssp(_archive(tmp_path / "many.ssp", many))
    zeros = bytes(64 << 20)
    with pytest.raises(ScenarioError, match="expands .*-fold"):
        read_ssp(_archive(tmp_path / "bomb.ssp", {**_genuine(ssd), "resources/zeros": zeros}))
    # a header lying about the size does not get the reader further than the text limit
    big_ssd = ssd.replace("</ssd:SystemStructureDescription>",
                          "<!--" + "x" * SSP_LIMITS.text_bytes + "--></ssd:SystemStructureDescription>")
    with pytest.raises(ScenarioError, match="larger than"):
        read_ssp(_archive(tmp_path / "big.ssp", {**_genuine(ssd), "SystemStructure.ssd": big_ssd}))


def test_a_dtd_in_the_ssd_is_refused(tmp_path, ssd):
    laughs = ('<?xml version="1.0"?><!DOCTYPE lolz [<!ENTITY lol "lol"><!ENTITY lol2 "&lol;&lol;&lol;">]>'
              + ssd.split("?>", 1)[1])
    with pytest.raises(ScenarioError, match="DTD"):
        read_ssp(_archive(tmp_path / "dtd.ssp", {**_genuine(ssd), "SystemStructure.ssd": laughs}))


@pytest.mark.parametrize("source,words", [
    ("../RingPack.fmu", "climbs out"), ("/opt/RingPack.fmu", "absolute"),
    ("file:///etc/passwd", "URI"), ("resources/Missing.fmu", "not an entry"),
])
def test_component_sources_must_be_entries_of_the_archive(tmp_path, ssd, source, words):
    text = ssd.replace('source="resources/RingPack.fmu"', f'source="{source}"')
    with pytest.raises(ScenarioError, match=f"component 'RingPack'.*{words}"):
        read_ssp(_archive(tmp_path / "src.ssp", {**_genuine(ssd), "SystemStructure.ssd": text}))


def test_not_a_zip_is_a_scenario_error(tmp_path):
    path = tmp_path / "junk.ssp"
    path.write_bytes(b"not a zip at all")
    with pytest.raises(ScenarioError, match="not a readable SSP archive"):
        read_ssp(path)


def test_fuzzed_archives_are_read_or_refused(tmp_path, ssd):
    data = _archive(tmp_path / "twin.ssp", _genuine(ssd)).read_bytes()
    counts = outcomes(tmp_path / "mutant.ssp", byte_mutants(data, np.random.default_rng(7), 300), read_ssp,
                      ScenarioError)
    assert counts["read"] > 10 and counts["refused"] > 100, counts
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mutant.ssp", "twin.ssp"]   # nothing extracted
