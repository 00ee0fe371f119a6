"""The FMUs at the edges of FMI in a plain C host: resource URIs and refused FMU states.

Resource URIs (FMI 2.0 section 2.1.6, RFC 8089): ``file:///path``, ``file:/path``,
``file://localhost/path``, a percent-encoded non-ASCII path (what pathlib and fmpy
write), the same path as raw UTF-8 and an upper-case scheme must each
instantiate, initialise and step, lean and standalone; a NULL, empty or
otherwise unusable location must make ``fmi2Instantiate`` return NULL with one
logged line naming what is wrong -- never a crash (pythonfmu 0.7.0 alone
crashed on all but ``file:///`` with an ASCII path).  The FMU is unpacked into
a directory named ``ré lo`` so that every legal form carries an escape.

FMU states: the host saves a state, then loads it back, a crafted one (the
right magic, a header length of 1.4e9) and a well-formed one it cannot use;
the *returned* statuses are checked: 0/0, fmi2Error from
``fmi2DeSerializeFMUstate``, fmi2Error from ``fmi2SetFMUstate``, and the
instance keeps stepping from where it was.

Every host runs in a subprocess under an address-space limit (nativehost.MEMORY_LIMIT).
"""
from __future__ import annotations

import json
import math
import struct
import urllib.parse
from pathlib import Path

import pytest
from fmpy import read_model_description
from fmuhelp import OMEGA, ring_inputs
from nativehost import compile_host, lines, run_host, unpack

H = math.radians(0.5) / OMEGA   # half a degree at MCR [s]
STEPS = "".join(f"step {k * H!r} {H!r}\n" for k in range(2))


@pytest.fixture(scope="module")
def host(tmp_path_factory):
    return compile_host(tmp_path_factory.mktemp("edges_host"))


@pytest.fixture(scope="module", params=["lean", "standalone"])
def unpacked(request, tmp_path_factory):
    """(library, GUID, resources directory) of RingPack.fmu unpacked below a directory ``ré lo``."""
    fmu = request.getfixturevalue("fmus" if request.param == "lean" else "standalone_fmus")["RingPack"]
    directory = tmp_path_factory.mktemp("uri") / "r\u00e9 lo"
    directory.mkdir()
    library, guid, _ = unpack(fmu, directory)
    return library, guid, directory / "resources"


def legal_forms(resources: Path) -> dict[str, str]:
    quoted = urllib.parse.quote(str(resources))
    return {"file:///": resources.as_uri(), "file:/": "file:" + quoted, "localhost": "file://localhost" + quoted,
            "raw UTF-8": "file://" + str(resources), "upper-case scheme": "FILE://" + quoted,
            "trailing slash": resources.as_uri() + "/"}


@pytest.mark.parametrize("form", ["file:///", "file:/", "localhost", "raw UTF-8", "upper-case scheme",
                                  "trailing slash"])
def test_every_legal_resource_uri_instantiates(host, unpacked, form):
    library, guid, resources = unpacked
    uri = legal_forms(resources)[form]
    proc = run_host(host, (library, guid, uri), STEPS, limited=True)
    assert proc.returncode == 0, f"{uri}: exit status {proc.returncode}: {proc.stdout[-800:]} {proc.stderr[-800:]}"
    assert lines(proc, "step") == [["0"], ["0"]] and "statuses 0" in proc.stdout


def illegal_forms(resources: Path) -> dict[str, tuple[str, str]]:
    """name -> (URI, a phrase the message must hold)."""
    quoted = urllib.parse.quote(str(resources))
    return {
        "NULL": ("NULL", "fmuResourceLocation is NULL"),
        "empty": ("", "fmuResourceLocation is empty"),
        "plain path": (str(resources), "is not a file: URI"),
        "http": ("http://example.com/resources", "is not a file: URI"),
        "remote host": ("file://example.com" + quoted, "names the host 'example.com'"),
        "relative": ("file:resources", "does not hold an absolute path"),
        "truncated escape": (resources.as_uri() + "%2", "malformed percent escape"),
        "bad escape": (resources.as_uri()[:-3] + "%zz", "malformed percent escape"),
        "NUL": (resources.as_uri() + "%00x", "encodes a NUL byte"),
        "query": (resources.as_uri() + "?x=1", "has a query"),
        "fragment": (resources.as_uri() + "#top", "has a fragment"),
        "not UTF-8": ("file://" + urllib.parse.quote(str(resources.parent)) + "/%FF", "is not UTF-8"),
        "missing": (resources.as_uri() + "/nothing", "does not exist"),
        "not the resources": (resources.parent.as_uri(), "no slavemodule.txt there"),
    }


@pytest.mark.parametrize("form", ["NULL", "empty", "plain path", "http", "remote host", "relative",
                                  "truncated escape", "bad escape", "NUL", "query", "fragment", "not UTF-8",
                                  "missing", "not the resources"])
def test_an_unusable_resource_uri_returns_null_with_one_line(host, unpacked, form):
    library, guid, resources = unpacked
    uri, phrase = illegal_forms(resources)[form]
    proc = run_host(host, (library, guid, uri), STEPS, limited=True)
    assert proc.returncode == 3 and "instantiate failed" in proc.stdout, (
        f"{uri!r}: exit status {proc.returncode}: {proc.stdout[-800:]} {proc.stderr[-800:]}")
    logged = lines(proc, "log")
    assert len(logged) == 1 and logged[0][0] == "3", proc.stdout
    assert phrase in " ".join(logged[0]), logged
    assert len(proc.stderr.splitlines()) == 1 and phrase in proc.stderr, proc.stderr


def _crafted_states(directory: Path, genuine: bytes) -> dict[str, Path]:
    (n,) = struct.unpack_from("<I", genuine, 8)
    header, body = json.loads(genuine[12:12 + n]), genuine[12 + n:]
    header["values"][0] = "not a number"          # well formed, but not a state of this interface
    text = json.dumps(header).encode()
    files = {"huge": b"RPFMUST\x02" + struct.pack("<I", 1409286144) + b"{}",
             "unusable": genuine[:8] + struct.pack("<I", len(text)) + text + body}
    for name, data in files.items():
        (directory / name).write_bytes(data)
    return {name: directory / name for name in files}


def test_refused_states_return_fmi2error_in_a_c_host(host, fmus, tmp_path):
    library, guid, uri = unpack(fmus["RingPack"], tmp_path / "fmu")
    md = read_model_description(str(fmus["RingPack"]))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    steps = lambda k0, k1: "".join("".join(f"set {vr[n]} {v!r}\n" for n, v in ring_inputs(k, H).items())  # noqa: E731
                                   + f"step {k * H!r} {H!r}\n" for k in range(k0, k1))
    get = f"get 2 {vr['ring[1].h_min']} {vr['ring[1].F_fric']}\n"
    saved = tmp_path / "saved"
    first = run_host(host, (library, guid, uri), steps(0, 2) + f"save {saved}\n", limited=True)
    assert lines(first, "save") == [["0"]] and saved.stat().st_size > 1000, first.stdout[-800:]
    crafted = _crafted_states(tmp_path, saved.read_bytes())
    script = (steps(0, 2) + get + f"load {saved}\n" + get + f"load {crafted['huge']}\n" + get
              + f"load {crafted['unusable']}\n" + get + steps(2, 3))
    proc = run_host(host, (library, guid, uri), script, limited=True)
    assert proc.returncode == 0 and "statuses 0" in proc.stdout, proc.stdout[-1500:] + proc.stderr[-800:]
    assert lines(proc, "deserialize") == [["0"], ["3"], ["0"]], proc.stdout
    assert lines(proc, "setstate") == [["0"], ["3"]], proc.stdout   # the huge claim gives no state to set
    values = lines(proc, "get")
    assert values[0] == values[1] == values[2] == values[3], values   # the same state, then refusals kept it
    assert lines(proc, "step")[-1] == ["0"]                           # and it steps on
    errors = [" ".join(f[1:]) for f in lines(proc, "log") if f[0] == "3"]
    assert len(errors) == 2, errors
    assert errors[0].startswith("fmi2DeSerializeFMUstate: ") and "1409286144" in errors[0], errors
    assert errors[1].startswith("fmi2SetFMUstate: ") and "is not a Real" in errors[1], errors
