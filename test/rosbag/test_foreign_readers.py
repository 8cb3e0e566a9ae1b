"""Every fixture bag, read by readers this project did not write.

Foxglove's ``mcap`` and ``mcap-ros2-support`` (pinned in requirements.txt) read each
MCAP fixture in time order and decode every message; the values must equal what
``rosbags`` decodes. The file structure is checked as the C++ mcap reader of Jazzy
uses it: every chunk holds messages and has a message index per channel that
points at exactly its messages, the summary's chunk indexes list those indexes,
channels carry ``offered_qos_profiles`` and ``topic_type_hash``, and the
``rosbag2`` metadata record is ``metadata.yaml`` itself (``ros_distro: jazzy``).
The sqlite3 fixture: the ``schema`` table and the ``metadata`` table say the same.
"""

import dataclasses
import sqlite3
import struct
from collections import defaultdict

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap.records import Chunk, MessageIndex
from mcap.stream_reader import StreamReader
from mcap_ros2.decoder import DecoderFactory
from rosbags.rosbag2 import Reader

from bag_helpers import BAGS
from irldc_ros import bagio

# Every fixture whose storage file is meant to be whole (``truncated`` is cut on purpose).
MCAP_BAGS = sorted(p.parent.name for p in BAGS.glob("*/*.mcap") if p.parent.name != "truncated")
SQLITE_BAGS = sorted(p.parent.name for p in BAGS.glob("*/*.db3"))


def metadata_yaml(bag):
    return yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]


def plain(value):
    """A decoded message (mcap_ros2's classes or rosbags' dataclasses) as nested dicts and lists."""
    if dataclasses.is_dataclass(value):
        return {f.name: plain(getattr(value, f.name)) for f in dataclasses.fields(value) if not f.name.startswith("_")}
    if hasattr(value, "__slots__") and not isinstance(value, (str, bytes)):
        return {name: plain(getattr(value, name)) for name in value.__slots__ if not name.startswith("_")}
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (bytes, bytearray)):
        return list(value)
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    return value


def chunk_messages(chunk):
    """{channel id: [(log_time, offset in the uncompressed chunk)]} of a chunk's message records."""
    if chunk.compression == "zstd":
        import zstandard
        data = zstandard.ZstdDecompressor().decompress(chunk.data, max_output_size=chunk.uncompressed_size)
    else:
        assert chunk.compression == "", f"unexpected chunk compression {chunk.compression!r}"
        data = chunk.data
    found, pos = defaultdict(list), 0
    while pos < len(data):
        op, length = data[pos], struct.unpack_from("<Q", data, pos + 1)[0]
        if op == 0x05:                                         # Message
            channel, _seq, log_time = struct.unpack_from("<HIQ", data, pos + 9)
            found[channel].append((log_time, pos))
        pos += 9 + length
    assert pos == len(data)
    return found


@pytest.mark.parametrize("name", MCAP_BAGS)
def test_foxglove_reads_every_mcap_fixture_in_time_order_as_rosbags_decodes_it(name):
    bag = BAGS / name
    path = next(bag.glob("*.mcap"))
    meta = metadata_yaml(bag)

    # The records as they lie in the file: each chunk with the message indexes written after it.
    with path.open("rb") as f:
        records = list(StreamReader(f, emit_chunks=True, validate_crcs=True).records)
    chunks = []
    for record in records:
        if isinstance(record, Chunk):
            chunks.append((record, {}))
        elif isinstance(record, MessageIndex):
            chunks[-1][1][record.channel_id] = sorted(record.records)
    assert chunks
    for i, (chunk, indexes) in enumerate(chunks):
        inside = chunk_messages(chunk)
        assert inside, f"chunk {i} holds no message"
        times = [t for entries in inside.values() for t, _ in entries]
        assert (chunk.message_start_time, chunk.message_end_time) == (min(times), max(times)), f"chunk {i}"
        assert indexes == {c: sorted(e) for c, e in inside.items()}, f"chunk {i}: message indexes"

    with path.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert len(summary.chunk_indexes) == len(chunks)
        for index, (chunk, indexes) in zip(summary.chunk_indexes, chunks):
            assert set(index.message_index_offsets) == set(indexes) and index.message_start_time <= index.message_end_time

        listed = {t["topic_metadata"]["name"]: t["topic_metadata"] for t in meta["topics_with_message_count"]}
        for channel in summary.channels.values():
            topic = listed[channel.topic]
            assert channel.metadata["topic_type_hash"] == topic["type_description_hash"], channel.topic
            assert yaml.safe_load(channel.metadata["offered_qos_profiles"]) == topic["offered_qos_profiles"]
            assert summary.schemas[channel.schema_id].name == topic["type"]
        assert summary.statistics.message_count == meta["message_count"]

        (embedded,) = [m for m in reader.iter_metadata() if m.name == "rosbag2"]
        assert yaml.safe_load(embedded.metadata["serialized_metadata"]) == meta
        assert meta["ros_distro"] == "jazzy"

        decoded = [(m.log_time, c.topic, plain(d)) for _s, c, m, d in reader.iter_decoded_messages(log_time_order=True)]
    assert [t for t, _, _ in decoded] == sorted(t for t, _, _ in decoded)
    assert len(decoded) == meta["message_count"]

    store = bagio.typestore()
    with Reader(bag) as reader:
        expected = [(t, c.topic, plain(store.deserialize_cdr(raw, c.msgtype))) for c, t, raw in reader.messages()]
    key = lambda m: (m[0], m[1], repr(m[2]))           # noqa: E731  (ties in time: any order)
    assert sorted(decoded, key=key) == sorted(expected, key=key)


@pytest.mark.parametrize("name", SQLITE_BAGS)
def test_a_sqlite3_fixture_says_jazzy_and_holds_its_metadata_yaml(name):
    bag = BAGS / name
    meta = metadata_yaml(bag)
    conn = sqlite3.connect(f"file:{next(bag.glob('*.db3'))}?mode=ro", uri=True)
    try:
        assert conn.execute("SELECT schema_version, ros_distro FROM schema").fetchall() == [(4, "jazzy")]
        (version, text), = conn.execute("SELECT metadata_version, metadata FROM metadata").fetchall()
    finally:
        conn.close()
    assert version == 9 and yaml.safe_load(text) == meta


def test_a_bag_flushed_before_its_first_message_has_no_message_less_chunk(tmp_path):
    """The recorder flushes its topics before anything arrives: they go outside chunks."""
    from std_msgs.msg import String
    from rclpy.serialization import serialize_message
    writer = bagio.SessionBagWriter(tmp_path / "early", "mcap")
    writer.add_topic("/irldc/session", "std_msgs/msg/String", bagio.bag_qos(1))
    writer.flush()
    for i in range(3):
        writer.write("/irldc/session", (i + 1) * 10**9, serialize_message(String(data=str(i))))
        writer.flush(sync=False)
    writer.close()
    with (tmp_path / "early" / "early.mcap").open("rb") as f:
        records = list(StreamReader(f, emit_chunks=True).records)
    chunks = [r for r in records if isinstance(r, Chunk)]
    assert len(chunks) == 3 and all(chunk_messages(c) for c in chunks)
    with (tmp_path / "early" / "early.mcap").open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert [d.data for _s, _c, _m, d in reader.iter_decoded_messages(log_time_order=True)] == ["0", "1", "2"]
