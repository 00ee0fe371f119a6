"""Feed crafted and mutated serialized states to the three FMUs through fmpy (run as a subprocess).

Usage: ``python state_fuzz_driver.py OUT_DIR SEED N RingPack.fmu Engine.fmu Lubricator.fmu``.

Per FMU: instance A runs a few steps and gives the genuine serialized state;
instance B is initialised and then receives, one after another: the genuine
state, pickles that would write a file (in the old pickle format and inside
the new one), empty and random bytes, headers claiming huge lengths, cuts of
the genuine state and N seeded mutants of it. After every case B must have
refused it -- ``fmi2DeSerializeFMUstate`` or ``fmi2SetFMUstate`` returning
fmi2Error with an fmi2Error-level message, outputs kept -- or taken a state that
steps (doStep returns fmi2OK or fmi2Discard); a returned status that disagrees
with the log is an anomaly. B is then put back to the genuine state. One JSON
line per FMU with counts and the anomalies found, then the process's peak
memory; the caller sees a crash as a non-zero exit status.  The process runs
under an address-space limit (``MEMORY_LIMIT``), so a claim that were honoured
fails instead of taking the machine down.

The byte layout is written here again from the documented format (magic, u32
little-endian header length, JSON header, body), independently of the FMU code.
"""
from __future__ import annotations

import json
import math
import pickle
import resource
import struct
import sys
from pathlib import Path

import numpy as np
from fmpy.fmi1 import FMICallException
from fmuhelp import OMEGA, Slave, ring_inputs

MAGIC = b"RPFMUST\x02"
OLD_MAGIC = b"RPFMUST\x01"
H_RING = math.radians(1.0) / OMEGA
INPUTS = {
    "RingPack": lambda k: ring_inputs(k, H_RING),
    "Engine": lambda k: {"load": 0.5},
    "Lubricator": lambda k: {"crank_angle": k * 0.2, "shaft_power": 1.1e6, "load": 0.75},
}
STEP = {"RingPack": H_RING, "Engine": 0.02, "Lubricator": 0.02}
MEMORY_LIMIT = 8 << 30   # address space of this process [bytes]
LEAVES = [0.0, -1.0, 1e308, -1e-300, 1 << 62, -(1 << 62), "x", None, True, False, [], {}, [1, 2, 3],
          "RingPack", 2 ** 40]


class Payload:
    """Unpickling this writes ``target`` (what the old state format let a saved state do)."""

    def __init__(self, target: str):
        self.target = target

    def __reduce__(self):
        return eval, (f"open({self.target!r}, 'w').write('pwned')",)


def frame(magic: bytes, header, body: bytes = b"") -> bytes:
    text = json.dumps(header).encode()
    return magic + struct.pack("<I", len(text)) + text + body


def split(data: bytes):
    (n,) = struct.unpack_from("<I", data, 8)
    return json.loads(data[12:12 + n]), data[12 + n:]


def _paths(node, prefix=()):
    """Every (path to a leaf) of a JSON document."""
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(node, list) and node:
        for i, v in enumerate(node):
            yield from _paths(v, prefix + (i,))
    else:
        yield prefix


def _replace(node, path, value):
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value


def mutants(genuine: bytes, rng, n: int):
    header, body = split(genuine)
    leaves = list(_paths(header))
    start = len(genuine) - len(body)
    for i in range(n):
        kind = i % 6
        data = bytearray(genuine)
        if kind == 0:
            for _ in range(int(rng.integers(1, 9))):
                pos = int(rng.integers(len(data)))
                data[pos] ^= 1 << int(rng.integers(8))
        elif kind == 1 and body:
            for _ in range(int(rng.integers(1, 4))):
                pos = int(rng.integers(start, len(data)))
                data[pos] ^= 1 << int(rng.integers(8))
        elif kind == 2:
            data = data[:int(rng.integers(len(data)))]
        elif kind == 3:
            data += rng.bytes(int(rng.integers(1, 64)))
        elif kind == 4:
            pos = int(rng.integers(len(data)))
            data[pos:pos + 16] = rng.bytes(16)
        else:
            h = json.loads(json.dumps(header))
            _replace(h, leaves[int(rng.integers(len(leaves)))], LEAVES[int(rng.integers(len(LEAVES)))])
            data = bytearray(frame(MAGIC, h, body))
        yield f"mutant{kind}", bytes(data)


def crafted(genuine: bytes, model: str, guid: str, target: str, rng):
    header, body = split(genuine)
    payload = pickle.dumps(Payload(target))
    yield "old_format_pickle", frame(OLD_MAGIC, {"format": 1, "model": model, "guid": guid}, payload)
    yield "pickle_as_body", frame(MAGIC, header, payload)
    yield "pickle_alone", payload
    yield "empty", b""
    yield "magic_only", MAGIC
    yield "header_length_4GiB", MAGIC + struct.pack("<I", 0xFFFFFFFF) + b"{}"
    yield "header_length_past_end", MAGIC + struct.pack("<I", 1 << 20) + b"{}"
    if header.get("solver") and header["solver"].get("encoding") == "fields":
        big = json.loads(json.dumps(header))
        big["solver"]["fields"][0]["shape"] = [1 << 40]
        yield "field_claims_8TiB", frame(MAGIC, big, body)
        big["solver"]["fields"][0]["shape"] = [1 << 31] * 8
        yield "field_claims_2e74_bytes", frame(MAGIC, big, body)
    other = json.loads(json.dumps(header))
    other["guid"] = "{00000000-0000-0000-0000-000000000000}"
    yield "other_guid", frame(MAGIC, other, body)
    for n in (1, 11, 12, 100, 10_000):
        yield f"random_{n}", rng.bytes(n)
    for keep in sorted({1, 8, 12, 20, len(genuine) // 2, len(genuine) - len(body), len(genuine) - 1}):
        yield f"cut_{keep}", genuine[:keep]


def fuzz(name: str, fmu: str, out_dir: Path, rng, n: int) -> dict:
    target = str(out_dir / f"written_by_pickle_{name}")
    inputs, h = INPUTS[name], STEP[name]
    a, b = Slave(fmu, f"{name}_a"), Slave(fmu, f"{name}_b")
    outs = [v for v, var in b.vars.items() if var.causality == "output" and var.type == "Real"]
    result = {"fmu": name, "cases": 0, "accepted": 0, "refused": 0, "steps": {}, "anomalies": []}
    refusals = set()
    try:
        assert a.initialize() == 0 and b.initialize() == 0
        for k in range(12):
            assert a.step(k * h, h, inputs(k)) == 0, a.messages[-3:]
        genuine = a.fmu.serializeFMUstate(a.fmu.getFMUstate())
        model, guid = a.md.coSimulation.modelIdentifier, a.md.guid
        b.fmu.setFMUstate(b.fmu.deSerializeFMUstate(genuine))
        if b.get(outs) != a.get(outs) or any(s >= 2 for s, _ in b.messages):
            result["anomalies"].append(("genuine state not taken", b.messages[-3:]))
        home = b.fmu.getFMUstate()
        cases = list(crafted(genuine, model, guid, target, rng)) + list(mutants(genuine, rng, n))
        for label, data in cases:
            result["cases"] += 1
            before, logged = b.get(outs), len(b.messages)
            try:
                state, status, call = b.fmu.deSerializeFMUstate(data), 0, "fmi2SetFMUstate: "
            except FMICallException as exc:
                state, status, call = None, exc.status, "fmi2DeSerializeFMUstate: "
            if state is not None:
                status = b.call(b.fmu.setFMUstate, state)
                b.fmu.freeFMUstate(state)
            errors = [m for s, m in b.messages[logged:] if s >= 3]
            if status not in (0, 3) or (status == 3) != bool(errors):
                result["anomalies"].append((label, f"{call}returned {status} with {len(errors)} error messages"))
            if errors:
                result["refused"] += 1
                refusals.add(errors[0][:200])
                if b.get(outs) != before:
                    result["anomalies"].append((label, "outputs changed by a refused state"))
                if not errors[0].startswith(call):
                    result["anomalies"].append((label, errors[0][:200]))
            else:
                result["accepted"] += 1
                if label in ("old_format_pickle", "pickle_as_body", "pickle_alone", "empty", "other_guid"):
                    result["anomalies"].append((label, "accepted"))
                k = 12
                step = b.step(k * h, h, inputs(k))
                result["steps"][str(step)] = result["steps"].get(str(step), 0) + 1
                if step not in (0, 2):
                    result["anomalies"].append((label, f"doStep returned {step}"))
            b.fmu.setFMUstate(home)
            del b.messages[:]
        if Path(target).exists():
            result["anomalies"].append(("pickle", "the pickle wrote its file"))
        result["refusal_messages"] = len(refusals)
        result["example_refusals"] = sorted(refusals)[::max(1, len(refusals) // 8)]
        b.fmu.freeFMUstate(home)
    finally:
        a.free()
        b.free()
    return result


def main(out_dir: str, seed: str, n: str, *fmus: str) -> None:
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT, MEMORY_LIMIT))
    rng = np.random.default_rng(int(seed))
    for path in fmus:
        name = Path(path).stem
        rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        result = fuzz(name, path, Path(out_dir), rng, int(n) if name == "RingPack" else int(n) // 3)
        result["maxrss_growth_kib"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - rss
        print(json.dumps(result), flush=True)
    print(json.dumps({"fmu": "end", "maxrss_kib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss}), flush=True)


if __name__ == "__main__":
    main(*sys.argv[1:])
