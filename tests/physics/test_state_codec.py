"""Solver states as plain data (ringpack.state_codec): bit-identical round trip, refusals, bounded fuzz.

A state read back must equal the state written bit for bit, also after a few
hundred steps with injection and starvation; anything that is not a state of
this simulator (another pack, another liner grid, truncated, extra bytes,
non-finite or negative volumes, a pickle) is refused with a message naming
what is wrong and leaves the simulator as it was. Seeded mutations of a
genuine state are either refused or give a state that passes every check.
"""
from __future__ import annotations

import dataclasses
import json
import math
import pickle
import struct
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

from ringpack import PackInputs, PackSimulator, load_model
from ringpack.state_codec import (ALLOWED, MAGIC, NONNEGATIVE, ROUNDING, StateFormatError, frame, state_from_bytes,
                                  state_to_bytes, unframe)

MODELS = Path(__file__).resolve().parents[2] / "models"
OMEGA = 96.7 * 2 * math.pi / 60
STEP = math.radians(1.0)


@pytest.fixture(scope="module")
def two_ring():
    return load_model(MODELS / "4t50mex_2ring.toml")


def _inputs(k: int) -> PackInputs:
    """Step k of a firing cycle at 1 deg, the lubricator injecting over 20 deg of each revolution."""
    theta = k * STEP
    p = 2.5e5 + 9e6 * math.exp(-(((theta % (2 * math.pi)) - 0.1) / 0.35) ** 2)
    return PackInputs(theta, OMEGA, p, 2.5e5, 470.0, 390.0, 3e-6 if k % 360 < 20 else 0.0)


def _run(sim, k0: int, k1: int):
    return [sim.step(_inputs(k), STEP / OMEGA).as_dict() for k in range(k0, k1)]


@pytest.fixture(scope="module")
def stepped(two_ring):
    """(simulator after 400 steps, its serialized state, the number of starved ring-steps)."""
    sim = PackSimulator(two_ring)
    starved = 0
    for k in range(400):
        out = sim.step(_inputs(k), STEP / OMEGA)
        starved += sum(r.starved > 0.5 for r in out.rings)
    return sim, sim.serialize(), starved


def _bits(state) -> list:
    """Every field as exact bytes (arrays) or IEEE bits (scalars), for bit-identical comparison."""
    out = []
    for f in dataclasses.fields(state):
        v = getattr(state, f.name)
        if isinstance(v, np.ndarray):
            out.append((f.name, v.dtype.str, v.shape, v.tobytes()))
        elif isinstance(v, tuple):
            out.append((f.name, tuple(struct.pack("<d", float(x)) for r in v for x in r)))
        else:
            out.append((f.name, type(v) is bool, struct.pack("<d", float(v))))
    return out


def test_round_trip_is_bit_identical_after_injection_and_starvation(two_ring, stepped):
    sim, blob, starved = stepped
    state = sim.get_state()
    assert starved > 50 and state.v_injected > 0 and state.v_consumed > 0   # the run went through both
    other = PackSimulator(two_ring)
    other.deserialize(blob)
    assert _bits(other.get_state()) == _bits(state)
    assert other.serialize() == blob
    k = state.step
    assert _run(other, k, k + 60) == _run(sim, k, k + 60)       # and it goes on identically
    sim.deserialize(blob)                                          # (put the fixture back)


def test_fresh_state_round_trips_too(two_ring):
    sim = PackSimulator(two_ring)
    other = PackSimulator(two_ring)
    other.deserialize(sim.serialize())
    assert _bits(other.get_state()) == _bits(sim.get_state()) and other.get_state().last_ring_outputs == ()


def test_header_names_format_versions_fields_dtypes_and_shapes(stepped):
    sim, blob, _ = stepped
    header, body = unframe(blob, MAGIC, "state")
    assert header["format"] == "ringpack-state" and header["version"] == 1 and header["type"] == "PackState"
    fields = {f["name"]: f for f in header["fields"]}
    assert fields["liner_h"]["dtype"] == "<f8" and fields["liner_h"]["shape"] == [sim.grid.n]
    assert fields["step"] == {"name": "step", "dtype": "<i8", "shape": []}
    assert fields["last_ring_outputs"]["count"] == 2
    assert [f["name"] for f in header["fields"]] == [f.name for f in dataclasses.fields(sim.get_state())]
    assert NONNEGATIVE <= set(fields) and set(ALLOWED) <= set(fields)   # the rules name real fields


def _refused(sim, data, *words):
    before = sim.serialize()
    with pytest.raises(StateFormatError) as info:
        sim.deserialize(data)
    message = str(info.value)
    assert all(w in message for w in words), message
    assert sim.serialize() == before                     # nothing changed
    return message


def _reframed(blob, change):
    header, body = unframe(blob, MAGIC, "state")
    header, body = change(header, bytes(body))
    return frame(MAGIC, header, body)


def _field(header, name):
    return next(f for f in header["fields"] if f["name"] == name)


def test_a_state_of_another_pack_or_grid_is_refused(two_ring, stepped):
    sim, blob, _ = stepped
    four = PackSimulator(load_model(MODELS / "4t50mex_pack4.toml"))
    _refused(four, blob, "h0", "shape")
    finer = PackSimulator(dataclasses.replace(two_ring, liner=dataclasses.replace(
        two_ring.liner, cell_size=two_ring.liner.cell_size / 2)))
    _refused(finer, blob, "liner_h")


@pytest.mark.parametrize("keep", [0, 5, 11, 40, -1, -8, -1000])
def test_truncated_state_is_refused(stepped, keep):
    sim, blob, _ = stepped
    _refused(sim, blob[:keep])


def test_extra_bytes_are_refused(stepped):
    sim, blob, _ = stepped
    _refused(sim, blob + b"\0", "declare", "body")


@pytest.mark.parametrize("name,value,words", [
    ("liner_h", math.nan, ("liner_h", "finite")),
    ("v_acc", -1e-9, ("v_acc", "negative")),
    ("v_consumed", -1.0, ("v_consumed", "negative")),
    ("direction", 0.5, ("direction",)),
    ("time", math.inf, ("time", "finite")),
])
def test_values_out_of_range_are_refused(stepped, name, value, words):
    sim, blob, _ = stepped
    state = sim.get_state()
    ref = getattr(state, name)
    bad = ref.copy() if isinstance(ref, np.ndarray) else value
    if isinstance(bad, np.ndarray):
        bad[0] = value
    forged = PackSimulator(sim.model)
    forged._state = dataclasses.replace(state, **{name: bad})
    _refused(sim, forged.serialize(), *words)


def test_h0_at_or_below_zero_is_accepted(stepped):
    """Heavy contact may drive the nominal separation to <= 0: not a reason to refuse."""
    sim, blob, _ = stepped
    state = sim.get_state()
    forged = PackSimulator(sim.model)
    forged._state = dataclasses.replace(state, h0=-np.abs(state.h0))
    sim.deserialize(forged.serialize())
    assert np.all(sim.get_state().h0 <= 0)
    sim.deserialize(blob)


@pytest.mark.parametrize("change,words", [
    (lambda h, b: ({**h, "solver_version": "0.0.1"}, b), ("solver_version",)),
    (lambda h, b: ({**h, "type": "EngineState"}, b), ("type",)),
    (lambda h, b: ({**h, "format": "npz"}, b), ("format",)),
    (lambda h, b: ({**h, "fields": h["fields"][::-1]}, b), ("fields",)),
    # a field left out (the last, `content_history`, has no bytes with the Reynolds film: the names differ)
    (lambda h, b: ({**h, "fields": h["fields"][:-1]}, b), ("fields", "do not match")),
    # a field with bytes left out (`gas`): the header declares fewer bytes than the body holds
    (lambda h, b: ({**h, "fields": [f for f in h["fields"] if f["name"] != "gas"]}, b), ("declare",)),
    (lambda h, b: (_set(h, "liner_h", dtype="<f4"), b), ("declare",)),
    (lambda h, b: (_set(h, "liner_h", dtype="|O"), b), ("liner_h", "dtype")),
    (lambda h, b: (_set(h, "step", dtype="<f8"), b), ("step",)),
    (lambda h, b: (_set(h, "liner_h", shape=[1 << 40]), b), ("declare",)),
    (lambda h, b: (_set(h, "h0", shape=[1 << 31, 1 << 31, 1 << 31]), b), ("declare",)),
    (lambda h, b: (_set(h, "last_ring_outputs", count=1 << 60), b), ("declare",)),
    (lambda h, b: (_set(h, "last_ring_outputs", count=1), b[:-8 * len(_field(h, "last_ring_outputs")["columns"])]),
     ("last_ring_outputs", "records")),
    (lambda h, b: (_set(h, "liner_h", extra="x"), b), ("liner_h",)),
    (lambda h, b: ([1, 2, 3], b), ("JSON object",)),
])
def test_headers_that_do_not_match_are_refused_before_reading(stepped, change, words):
    sim, blob, _ = stepped
    _refused(sim, _reframed(blob, change), *words)


def _set(header, name, **changes):
    header = json.loads(json.dumps(header))
    _field(header, name).update(changes)
    return header


def test_a_boolean_byte_other_than_0_or_1_is_refused(stepped):
    sim, blob, _ = stepped
    header, body = unframe(blob, MAGIC, "state")
    offset = 0
    for f in header["fields"]:
        if f["name"] == "started":
            break
        if "columns" in f:
            offset += sum(8 * f["count"] for _ in f["columns"])
        else:
            offset += {"<f8": 8, "<i8": 8, "|b1": 1}[f["dtype"]] * math.prod(f["shape"])
    raw = bytearray(body)
    raw[offset] = 2
    _refused(sim, frame(MAGIC, header, bytes(raw)), "started")


def test_huge_declared_lengths_are_refused_before_allocating(stepped):
    sim, blob, _ = stepped
    claims = [MAGIC + struct.pack("<I", 0xFFFFFFFF) + b"{}",
              MAGIC + struct.pack("<I", 1000) + b"{}",
              _reframed(blob, lambda h, b: (_set(h, "liner_h", shape=[1 << 40]), b)),
              _reframed(blob, lambda h, b: (_set(h, "last_ring_outputs", count=1 << 50), b))]
    tracemalloc.start()
    try:
        for data in claims:
            with pytest.raises(StateFormatError):
                sim.deserialize(data)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 4 * len(blob) + (1 << 20), peak      # a few copies of the input at most


class _Payload:
    """A pickle that would write a file when unpickled (what the old format ran)."""

    def __init__(self, target):
        self.target = str(target)

    def __reduce__(self):
        return eval, (f"open({self.target!r}, 'w').write('pwned')",)


def test_a_pickle_is_never_run(stepped, tmp_path):
    sim, blob, _ = stepped
    target = tmp_path / "written_by_pickle"
    payload = pickle.dumps(_Payload(target))
    header, _ = unframe(blob, MAGIC, "state")
    for data in (payload, blob[:len(blob) - len(unframe(blob, MAGIC, "state")[1])] + payload,
                 frame(MAGIC, header, payload), MAGIC + payload):
        _refused(sim, data)
    assert not target.exists()


def _mutants(blob: bytes, rng: np.random.Generator, n: int):
    """Seeded mutations of a genuine state: bit flips, byte writes, cuts, tails, header edits."""
    header, body = unframe(blob, MAGIC, "state")
    header_end = len(blob) - len(body)
    leaves = [0.0, -1.0, 1e308, -1e-300, 1 << 62, -(1 << 62), "x", None, True, [], {}, [1] * 3]
    for i in range(n):
        kind = i % 6
        data = bytearray(blob)
        if kind == 0:                                   # bit flips anywhere
            for _ in range(int(rng.integers(1, 9))):
                pos = int(rng.integers(len(data)))
                data[pos] ^= 1 << int(rng.integers(8))
        elif kind == 1:                                 # bit flips in the arrays only
            for _ in range(int(rng.integers(1, 4))):
                pos = int(rng.integers(header_end, len(data)))
                data[pos] ^= 1 << int(rng.integers(8))
        elif kind == 2:                                 # cut
            data = data[:int(rng.integers(len(data)))]
        elif kind == 3:                                 # random tail
            data += rng.bytes(int(rng.integers(1, 64)))
        elif kind == 4:                                 # random bytes over a stretch
            pos = int(rng.integers(len(data)))
            data[pos:pos + 16] = rng.bytes(16)
        else:                                           # one header entry replaced
            h = json.loads(json.dumps(header))
            spec = h["fields"][int(rng.integers(len(h["fields"])))]
            key = sorted(spec)[int(rng.integers(len(spec)))]
            spec[key] = leaves[int(rng.integers(len(leaves)))]
            data = bytearray(frame(MAGIC, h, bytes(body)))
        yield bytes(data)


def _valid(sim, reference) -> None:
    """Every check the codec promises, on an accepted state."""
    state = sim.get_state()
    for f in dataclasses.fields(state):
        v, r = getattr(state, f.name), getattr(reference, f.name)
        if isinstance(r, np.ndarray):
            assert v.shape == r.shape and v.dtype == r.dtype and np.all(np.isfinite(v))
        elif isinstance(r, tuple):
            assert len(v) in (0, len(r)) and all(math.isfinite(x) for rec in v for x in rec)
        else:
            assert isinstance(v, (bool, int, float)) and math.isfinite(v)
        if f.name in NONNEGATIVE:
            assert np.all(np.asarray(v) >= -ROUNDING)
    assert state.direction in (-1.0, 1.0)


def test_fuzzed_states_are_refused_or_valid(two_ring, stepped):
    sim, blob, _ = stepped
    reference = sim.get_state()
    target = PackSimulator(two_ring)
    rng = np.random.default_rng(20240613)
    accepted = refused = 0
    for data in _mutants(blob, rng, 3000):
        before = target.checkpoint()          # the state object itself: replaced only on success
        try:
            target.deserialize(data)
        except StateFormatError:
            refused += 1
            assert target.checkpoint() is before
            continue
        accepted += 1
        _valid(target, reference)
        assert state_from_bytes(target.serialize(), reference) is not None
    for n in (0, 1, 7, 12, 100, 5000):
        with pytest.raises(StateFormatError):
            target.deserialize(rng.bytes(n))
    print(f"{accepted} mutants accepted, {refused} refused")
    assert accepted > 100 and refused > 1000, (accepted, refused)   # both paths were exercised


def test_state_to_bytes_refuses_what_it_cannot_carry(stepped):
    sim, _, _ = stepped
    state = sim.get_state()
    with pytest.raises(TypeError, match="h0"):
        state_to_bytes(dataclasses.replace(state, h0=state.h0.astype(object)))
    with pytest.raises(TypeError, match="step"):
        state_to_bytes(dataclasses.replace(state, step="7"))
