"""Recordings given to ``twin replay`` / ``--recover`` are untrusted: claims, bombs, lying indexes, fuzz.

A run file may come from anywhere. Reading it keeps what is readable and
stops, with a note saying where and why, at a record claiming more bytes than
the file has, a chunk declaring more than the limits, a chunk that
decompresses to more than it declares (a decompression bomb) -- each without
allocating what the claim asks for. The index in the summary section is never
followed, so a truncated or lying index changes nothing. Seeded mutations of a
real recording end in a summary or a one-line error, never a traceback.
"""
from __future__ import annotations

import io
import json
import struct
import tracemalloc
import zlib

import lz4.frame
import numpy as np
import pytest
import zstandard
from mcap.data_stream import RecordBuilder
from mcap.records import Channel, Chunk, Header, Message, Schema

from twinfuzz import byte_mutants
from twinrecords import record_synthetic
from twin.cli import main
from twin.errors import RecordingError
from twin.mcapio import ReadLimits, read_run, recover

MAGIC = b"\x89MCAP0\r\n"
CHUNK_OPCODE = 0x06


def _bytes(*records) -> bytes:
    builder = RecordBuilder()
    for record in records:
        record.write(builder)
    return builder.end()


def _inner(n: int, start: int = 0) -> bytes:
    """Schema, channel and n JSON messages on /engine, as chunk content."""
    messages = [Message(channel_id=1, sequence=start + i, log_time=start + i, publish_time=start + i,
                        data=json.dumps({"crank_angle": float(start + i)}).encode()) for i in range(n)]
    return _bytes(Schema(id=1, name="engine", encoding="jsonschema", data=b"{}"),
                  Channel(id=1, schema_id=1, topic="/engine", message_encoding="json", metadata={}), *messages)


def _chunk(content: bytes, compressed: bytes | None = None, compression: str = "", declared: int | None = None):
    return Chunk(compression=compression, data=content if compressed is None else compressed,
                 message_start_time=0, message_end_time=0, uncompressed_crc=zlib.crc32(content),
                 uncompressed_size=len(content) if declared is None else declared)


def _file(*records, tail: bytes = b"") -> bytes:
    return MAGIC + _bytes(Header(profile="", library="test"), *records) + tail


def _read_bounded(path, limits=ReadLimits()):
    """read_run with the Python heap's peak over the call. [bytes]"""
    tracemalloc.start()
    try:
        run = read_run(path, limits)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    return run, peak


def test_a_record_claiming_gigabytes_stops_the_read_without_allocating(tmp_path):
    path = tmp_path / "claim.mcap"
    path.write_bytes(_file(_chunk(_inner(50)), tail=struct.pack("<BQ", CHUNK_OPCODE, 1 << 40) + b"\0" * 64))
    run, peak = _read_bounded(path)
    assert len(run.topic("/engine")[1]) == 50 and not run.complete
    assert "RecordLengthLimitExceeded" in run.note and f"of {path.stat().st_size}" in run.note
    assert peak < 8 << 20, peak


def test_a_chunk_whose_fields_claim_gigabytes_is_refused(tmp_path):
    good = _bytes(_chunk(_inner(20)))
    body = struct.pack("<QQQI", 0, 0, 1 << 40, 0) + struct.pack("<I", 4) + b"zstd" + struct.pack("<Q", 1 << 40)
    path = tmp_path / "fields.mcap"
    path.write_bytes(_file(tail=good + struct.pack("<BQ", CHUNK_OPCODE, len(body) + 16) + body + b"\0" * 16))
    run, peak = _read_bounded(path)
    assert len(run.messages) == 20 and "more than the limit" in run.note, run.note
    assert peak < 8 << 20, peak


def _zero_stream(compressor, total: int) -> bytes:
    """Compressed form of ``total`` zero bytes, made in 1 MiB pieces (never held whole)."""
    out = io.BytesIO()
    zeros = bytes(1 << 20)
    for _ in range(total >> 20):
        out.write(compressor.compress(zeros))
    out.write(compressor.flush())
    return out.getvalue()


@pytest.mark.parametrize("compression", ["zstd", "lz4"])
def test_a_decompression_bomb_stops_at_its_claim(tmp_path, compression):
    total = 256 << 20      # 256 MiB of zeros in a few hundred kilobytes
    if compression == "zstd":
        bomb = _zero_stream(zstandard.ZstdCompressor().compressobj(), total)
    else:
        compressor = lz4.frame.LZ4FrameCompressor()
        bomb = compressor.begin() + _zero_stream(compressor, total)
    assert len(bomb) < total // 200
    path = tmp_path / f"bomb_{compression}.mcap"
    path.write_bytes(_file(_chunk(_inner(30)), _chunk(b"\0" * 1000, bomb, compression, declared=1000)))
    run, peak = _read_bounded(path)
    assert len(run.messages) == 30 and "decompresses to more than" in run.note, run.note
    assert peak < 16 << 20, peak
    # declaring its true size does not help: over the per-chunk limit (here lowered to 64 MiB)
    path.write_bytes(_file(_chunk(_inner(30)), _chunk(b"", bomb, compression, declared=total)))
    run, peak = _read_bounded(path, ReadLimits(max_chunk_bytes=64 << 20))
    assert len(run.messages) == 30 and "more than the limit of 67108864" in run.note, run.note
    assert peak < 16 << 20, peak


def test_limits_on_all_chunks_and_messages_together(tmp_path):
    path = tmp_path / "many.mcap"
    chunks = [_chunk(_inner(100, start=100 * k)) for k in range(10)]
    path.write_bytes(_file(*chunks))
    size = chunks[0].uncompressed_size
    run = read_run(path, ReadLimits(max_total_bytes=int(3.5 * size)))
    assert len(run.messages) == 300 and "in all" in run.note
    run = read_run(path, ReadLimits(max_messages=450))
    assert len(run.messages) == 450 and "450 messages" in run.note
    assert read_run(path).note == "read linearly; the file ends without its footer"


def _footer_at(data: bytes) -> int:
    return len(data) - 8 - (1 + 8 + 8 + 8 + 4)


def test_a_truncated_or_lying_index_changes_nothing(tmp_path):
    _, path, _, _, _ = record_synthetic(tmp_path, steps=200, background=False)
    data = path.read_bytes()
    whole = read_run(path)
    assert whole.complete and not whole.note
    footer = _footer_at(data)
    (summary_start,) = struct.unpack_from("<Q", data, footer + 9)
    assert 0 < summary_start < footer
    cut = tmp_path / "cut_index.mcap"
    cut.write_bytes(data[:summary_start + 20])           # inside the summary: the index is truncated
    run = read_run(cut)
    assert not run.complete and len(run.messages) == len(whole.messages)
    lying = bytearray(data)
    struct.pack_into("<QQ", lying, footer + 9, len(data) * 7, 3)   # summary offsets past the end
    noise = np.random.default_rng(1).bytes(footer - summary_start - 16)
    lying[summary_start + 16:footer] = noise                        # and the index itself garbage
    bad = tmp_path / "lying_index.mcap"
    bad.write_bytes(bytes(lying))
    run = read_run(bad)
    assert len(run.messages) == len(whole.messages)
    assert [m.data for m in run.messages] == [m.data for m in whole.messages]
    fixed = tmp_path / "fixed.mcap"
    recover(bad, fixed)
    assert read_run(fixed).complete and len(read_run(fixed).messages) == len(whole.messages)


def test_csv_file_names_from_topics_stay_in_the_folder(tmp_path):
    from twin.replay import export_csv

    path = tmp_path / "topics.mcap"
    inner = _bytes(Schema(id=1, name="x", encoding="jsonschema", data=b"{}"),
                   *[Channel(id=i, schema_id=1, topic=t, message_encoding="json", metadata={})
                     for i, t in enumerate(["/../../escape", "/" + "x" * 5000, "/a b\\c", ".."], start=1)],
                   *[Message(channel_id=i, sequence=0, log_time=1, publish_time=1, data=b'{"v": 1.0}')
                     for i in range(1, 5)])
    path.write_bytes(_file(_chunk(inner)))
    files = export_csv(path, tmp_path / "csv")
    assert len(files) == 4 and all(f.parent == tmp_path / "csv" for f in files)
    assert {f.name for f in files} >= {".._.._escape.csv", "a_b_c.csv", "topic.csv"}


def test_messages_that_are_not_the_twins_json_are_a_recording_error(tmp_path):
    path = tmp_path / "not_json.mcap"
    inner = _bytes(Schema(id=1, name="engine", encoding="jsonschema", data=b"{}"),
                   Channel(id=1, schema_id=1, topic="/engine", message_encoding="json", metadata={}),
                   Message(channel_id=1, sequence=0, log_time=5, publish_time=5, data=b"\xff\x00 not json"))
    path.write_bytes(_file(_chunk(inner)))
    with pytest.raises(RecordingError, match="/engine.*log time 5"):
        read_run(path).topic("/engine")


def test_fuzzed_recordings_replay_or_fail_in_one_line(tmp_path, capsys):
    _, path, _, _, _ = record_synthetic(tmp_path, steps=60, chunk_kib=4, background=False)
    data = path.read_bytes()
    rng = np.random.default_rng(13)
    statuses = {0: 0, 1: 0}
    target = tmp_path / "mutant.mcap"
    for k, mutant in enumerate(byte_mutants(data, rng, 120)):
        target.write_bytes(mutant)
        argv = ["replay", str(target)] + (["--csv", str(tmp_path / "csv")] if k % 4 == 0 else [])
        if k % 10 == 1:
            argv += ["--recover", str(tmp_path / "recovered.mcap")]
        status = main(argv)                        # an escaping exception fails the test
        statuses[status] += 1
        if status == 1:
            err = capsys.readouterr().err.strip()
            assert err.startswith("twin replay: ") and "\n" not in err, err
    assert statuses[0] > 60, statuses         # most mutants keep a readable part
