"""``twin replay`` over long and strange recordings: memory that does not grow with the length, one clean line.

The long recording is synthetic (:mod:`twinlong`: written straight with the MCAP
writer, a twin recording's channels and metadata); each replay runs in a child
process under a 1 GiB address-space limit and a timeout (:mod:`twinproc`), its
peak resident memory measured with ``wait4``. Timing is not asserted.
"""
from __future__ import annotations

import io
import zlib

import zstandard
from mcap.records import Channel, Chunk, Header, Message, Schema
from mcap.data_stream import RecordBuilder

from twinlong import write_long_recording
from twinproc import one_line, run_twin

MIB = 1 << 20


def _replay(tmp_path, path, name):
    return run_twin(["replay", str(path), "--plot", str(tmp_path / f"plots_{name}"), "--csv",
                     str(tmp_path / f"csv_{name}"), "--no-progress"], tmp_path)


def test_replay_memory_does_not_grow_with_the_recording(tmp_path):
    """20 and 200 cycles (10x the messages): the same peak memory to 40 MiB, below 500 MB."""
    short = write_long_recording(tmp_path / "short.mcap", cycles=20, liner=46)
    long = write_long_recording(tmp_path / "long.mcap", cycles=200, liner=46)
    (p_short, rss_short), (p_long, rss_long) = _replay(tmp_path, short, "short"), _replay(tmp_path, long, "long")
    for proc in (p_short, p_long):
        assert proc.returncode == 0 and "Traceback" not in proc.stderr, proc.stderr[-2000:]
    assert "oil_balance.png" in p_long.stdout and "liner_film.png" in p_long.stdout
    assert "200 cycles" in p_long.stdout.split("whole cycles", 1)[1]          # the totals saw every cycle
    assert rss_long < 500e6, rss_long
    assert rss_long - rss_short < 40 * MIB, (rss_short, rss_long)
    lines = (tmp_path / "csv_long" / "engine.csv").read_text().count("\n")
    assert lines == 200 * 90 + 1 + 1                                            # every step, and the header


def _tiny_messages_chunk(declared_messages: int, compress: bool) -> Chunk:
    """A chunk of ``declared_messages`` tiny messages, its size declared truly; zstd of one repeated MiB."""
    builder = RecordBuilder()
    Schema(id=1, name="x", encoding="jsonschema", data=b"{}").write(builder)
    Channel(id=1, schema_id=1, topic="/t", message_encoding="json", metadata={}).write(builder)
    head = builder.end()
    builder = RecordBuilder()
    Message(channel_id=1, sequence=0, log_time=1, publish_time=1, data=b"{}").write(builder)
    one = builder.end()
    per_mib = MIB // len(one)
    block = one * per_mib
    blocks = -(-declared_messages // per_mib)
    size = len(head) + len(block) * blocks
    if compress:
        c = zstandard.ZstdCompressor().compressobj()
        out = io.BytesIO()
        out.write(c.compress(head))
        for _ in range(blocks):
            out.write(c.compress(block))
        out.write(c.flush())
        return Chunk(compression="zstd", data=out.getvalue(), message_start_time=0, message_end_time=0,
                     uncompressed_crc=0, uncompressed_size=size)
    data = head + block * blocks
    return Chunk(compression="", data=data, message_start_time=0, message_end_time=0,
                 uncompressed_crc=zlib.crc32(data), uncompressed_size=size)


def _mcap(*records) -> bytes:
    builder = RecordBuilder()
    Header(profile="", library="test").write(builder)
    for r in records:
        r.write(builder)
    return b"\x89MCAP0\r\n" + builder.end()


def test_a_chunk_declaring_32_million_tiny_messages_is_one_line(tmp_path):
    """The crafted file of the issue: ~1 GiB declared, 32.5 M messages, well under a MB on disk."""
    chunk = _tiny_messages_chunk(32_500_000, compress=True)
    path = tmp_path / "tiny.mcap"
    path.write_bytes(_mcap(chunk))
    assert path.stat().st_size < 1 * MIB
    proc, rss = run_twin(["replay", str(path), "--no-progress"], tmp_path)
    err = one_line(proc)
    assert "no message could be read" in err and "more than the limit of 67108864" in err, err
    assert rss < 300e6, rss


def test_a_chunk_within_the_limit_of_tiny_messages_replays_in_bounded_memory(tmp_path):
    """500,000 messages in one 16 MiB chunk: read one by one, counted, not held."""
    path = tmp_path / "many.mcap"
    path.write_bytes(_mcap(_tiny_messages_chunk(500_000, compress=True)))
    proc, rss = run_twin(["replay", str(path), "--no-progress"], tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    counted = int(proc.stdout.split("simulated", 1)[1].split("s,", 1)[1].split("messages")[0])
    assert counted >= 500_000
    assert rss < 300e6, rss


def test_replay_of_a_device_a_fifo_and_a_cut_file(tmp_path):
    import os

    proc, _ = run_twin(["replay", "/dev/zero"], tmp_path, timeout=60)
    assert "/dev/zero: not a regular file (a character device)" in one_line(proc)
    fifo = tmp_path / "pipe.mcap"
    os.mkfifo(fifo)
    proc, _ = run_twin(["replay", str(fifo)], tmp_path, timeout=60)
    assert "not a regular file (a FIFO)" in one_line(proc)
    whole = write_long_recording(tmp_path / "whole.mcap", cycles=1, liner=4).read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(whole[:100])
    proc, _ = run_twin(["replay", str(cut)], tmp_path, timeout=60)
    err = one_line(proc)
    assert str(cut) in err and "no message could be read" in err
