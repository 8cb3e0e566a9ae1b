"""Hostile bags (issue 12): nothing from a bag is imported or run, reading is bounded, every problem one line.

The crafted bags are small copies of the fixtures, edited here.
"""

import os
import shutil
import sqlite3
import struct
import time
import zlib

import pytest
import yaml

from bag_helpers import BAGS, executable, run_tool

from irldc_ros import bagcheck
from irldc_ros.bagio import BagError, open_bag


def copy(tmp_path, fixture="grid_short"):
    dst = tmp_path / fixture
    shutil.copytree(BAGS / fixture, dst)
    return dst


def edit_metadata(bag, change):
    path = bag / "metadata.yaml"
    doc = yaml.safe_load(path.read_text())
    change(doc["rosbag2_bagfile_information"])
    path.write_text(yaml.safe_dump(doc, sort_keys=False))


def refused(bag, match, seconds=10):
    t0 = time.monotonic()
    with pytest.raises(BagError, match=match) as info:
        open_bag(bag)
    assert time.monotonic() - t0 < seconds
    assert str(info.value).startswith(f"{bag}: ") and "\n" not in str(info.value)
    return info.value


def storage_file(bag):
    name, = [p for p in bag.iterdir() if p.suffix in (".mcap", ".db3")]
    return name


# ------------------------------------------------------------------ metadata.yaml
def _topic0(key, value):
    def change(meta):
        meta["topics_with_message_count"][0]["topic_metadata"][key] = value
    return change


@pytest.mark.parametrize("change, problem", [
    (lambda m: m.update(message_count=float("inf")), "message_count: expected an integer"),
    (lambda m: m.update(message_count=-1), "message_count: expected an integer"),
    (lambda m: m.update(custom_data=[1]), "custom_data: expected a mapping"),
    (lambda m: m.update(custom_data={"recording": 5}), "custom_data: expected a mapping"),
    (lambda m: m.update(compression_mode=5), "compression_mode: expected a string"),
    (lambda m: m.update(compression_mode="FILE"), "compressed bags are not supported"),
    (lambda m: m.update(version="9"), "version: expected a positive integer"),
    (lambda m: m.update(version=10), "newer than this reader knows"),
    (lambda m: m.update(storage_identifier=["mcap"]), "is not supported"),
    (lambda m: m.update(relative_file_paths="x.mcap"), "relative_file_paths: expected a list"),
    (lambda m: m.update(relative_file_paths=["a.mcap", "a.mcap"]), "a file is listed twice"),
    (lambda m: m.update(relative_file_paths=[]), "lists no storage file"),
    (lambda m: m.update(relative_file_paths=["grid_short.mcap", "b.mcap"]), "storage file b.mcap is missing"),
    (lambda m: m.update(duration=None), "duration: expected"),
    (lambda m: m.update(topics_with_message_count={"a": 1}), "topics_with_message_count: expected a list"),
    (_topic0("name", ["/irldc/mode"]), r"\.name: expected a topic name"),
    (_topic0("type", "os/path/join"), r"\.type: expected pkg/msg/Type"),
    (_topic0("offered_qos_profiles", 5), "offered_qos_profiles"),
    (lambda m: m["topics_with_message_count"][0].update(message_count="3"), r"\.message_count"),
    (lambda m: m["topics_with_message_count"].append(m["topics_with_message_count"][0]), "listed twice"),
])
def test_bad_metadata_is_one_line_naming_the_field(tmp_path, change, problem):
    bag = copy(tmp_path)
    edit_metadata(bag, change)
    refused(bag, problem)


def test_metadata_that_is_not_yaml_nested_or_a_fifo(tmp_path):
    bag = copy(tmp_path)
    meta = bag / "metadata.yaml"
    meta.write_text("rosbag2_bagfile_information: " + "[" * 20000 + "]" * 20000)
    refused(bag, "not valid YAML")
    meta.unlink()
    os.mkfifo(meta)
    refused(bag, "metadata.yaml: not a regular file", seconds=5)
    meta.unlink()
    meta.symlink_to("/dev/zero")
    refused(bag, "metadata.yaml: not a regular file", seconds=5)


# ------------------------------------------------------------------ storage files
def test_a_storage_file_that_is_a_fifo_or_a_device_is_refused_at_once(tmp_path):
    for fixture in ("grid_short", "grid_short_sqlite3"):
        bag = copy(tmp_path, fixture)
        data = storage_file(bag)
        data.unlink()
        os.mkfifo(data)
        refused(bag, f"storage file {data.name} is not a regular file", seconds=5)
        proc = run_tool("irldc-replay", bag, "--json", "-", "--no-progress", timeout=60)
        assert proc.returncode == 1 and "Traceback" not in proc.stderr
        assert proc.stderr.strip().splitlines() == [f"irldc-replay: {bag}: storage file {data.name} is not a "
                                                    "regular file"]


def test_a_db3_that_is_dev_zero_or_huge_beside_a_journal_is_never_copied(tmp_path):
    bag = copy(tmp_path, "grid_short_sqlite3")
    data = storage_file(bag)
    journal = bag / (data.name + "-journal")
    journal.write_bytes(b"\0" * 512)
    data.unlink()
    data.symlink_to("/dev/zero")
    refused(bag, "is not a regular file", seconds=5)
    data.unlink()
    with open(data, "wb") as f:                 # sparse: costs no disk
        f.truncate(bagcheck.MAX_STORAGE_BYTES + 1)
    refused(bag, f"is {bagcheck.MAX_STORAGE_BYTES + 1} bytes, more than the", seconds=5)
    data.unlink()
    shutil.copy(BAGS / "grid_short_sqlite3" / data.name, data)
    journal.unlink()
    os.mkfifo(journal)
    refused(bag, "journal is not a regular file", seconds=5)


def sqlite_bag(tmp_path, *statements):
    bag = copy(tmp_path, "grid_short_sqlite3")
    conn = sqlite3.connect(storage_file(bag))
    for sql in statements:
        conn.execute(sql)
    conn.commit()
    conn.close()
    return bag


RECURSIVE = "WITH RECURSIVE c(x) AS (SELECT 1 UNION ALL SELECT x + 1 FROM c)"


@pytest.mark.parametrize("statements, problem", [
    (["DROP TABLE schema", f"CREATE VIEW schema AS {RECURSIVE} SELECT x AS schema_version, 'j' AS ros_distro FROM c"],
     "schema is a view, not a plain table"),
    (["ALTER TABLE messages RENAME TO m0",
      f"CREATE VIEW messages AS {RECURSIVE} SELECT x AS id, 1 AS topic_id, x AS timestamp, x'00' AS data FROM c"],
     "messages is a view"),
    (["DROP TABLE topics", "CREATE VIRTUAL TABLE topics USING fts5(id, name, type)"], "virtual table"),
    (["DROP TABLE messages", "CREATE TABLE messages(id INTEGER PRIMARY KEY, topic_id INTEGER, timestamp INTEGER, "
      "data BLOB AS (zeroblob(1000000000)))", "INSERT INTO messages(topic_id, timestamp) VALUES (1, 1)"],
     "generated columns"),
    (["UPDATE messages SET data = 1000000000 WHERE id = 1"], "a messages row is not"),
    (["UPDATE topics SET name = x'00' WHERE id = 1"], "a topics row is not"),
    (["DROP TABLE topics"], "no topics table"),
])
def test_sqlite3_storage_is_read_as_plain_tables_only(tmp_path, statements, problem):
    bag = sqlite_bag(tmp_path, *statements)
    refused(bag, problem, seconds=10)


def test_a_sqlite3_read_gives_up_at_its_deadline():
    t0 = time.monotonic()
    conn = bagcheck._connect(BAGS / "grid_short_sqlite3" / "grid_short_sqlite3.db3", read_only=True, seconds=0.3)
    with pytest.raises(sqlite3.OperationalError, match="interrupted"):
        conn.execute(f"{RECURSIVE} SELECT count(*) FROM c").fetchall()
    assert time.monotonic() - t0 < 5


# ------------------------------------------------------------------ MCAP chunks
def zstd_bag(tmp_path, payload=200_000):
    """A finished MCAP bag with one zstd chunk holding one std_msgs/String of `payload` bytes."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.rosbag2.enums import CompressionFormat, CompressionMode
    from rosbags.typesys import Stores, get_typestore
    store = get_typestore(Stores.ROS2_JAZZY)
    path = tmp_path / "zstd"
    writer = Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)
    writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
    writer.open()
    conn = writer.add_connection("/blob", "std_msgs/msg/String", typestore=store)
    String = store.types["std_msgs/msg/String"]
    raw = store.serialize_cdr(String(data="a" * payload), "std_msgs/msg/String")
    writer.write(conn, 1000, raw)
    writer.close()
    edit_metadata(path, lambda m: m.update(compression_mode="", compression_format=""))   # chunk compression only
    return path


def chunk_sizes(bag):
    """The file offsets of the uncompressed-size fields (chunk header and chunk index) of the one chunk."""
    data = storage_file(bag).read_bytes()
    pos = 8
    pos += 9 + struct.unpack_from("<Q", data, pos + 1)[0]          # the header record
    assert data[pos] == 0x06
    (size,) = struct.unpack_from("<Q", data, pos + 9 + 16)
    packed = struct.pack("<Q", size)
    where = [i for i in range(len(data) - 7) if data[i:i + 8] == packed]
    assert pos + 9 + 16 in where and len(where) == 2
    return size, where


def set_chunk_size(bag, new):
    size, where = chunk_sizes(bag)
    path = storage_file(bag)
    data = bytearray(path.read_bytes())
    for i in where:
        data[i:i + 8] = struct.pack("<Q", new)
    path.write_bytes(bytes(data))


def test_a_zstd_chunk_of_the_size_it_announces_is_read(tmp_path):
    bag = open_bag(zstd_bag(tmp_path))
    assert [len(m.raw) for m in bag.messages] == [200_000 + 9]


def test_a_chunk_announcing_more_than_the_limit_is_refused_unread(tmp_path):
    bag = zstd_bag(tmp_path)
    set_chunk_size(bag, 1 << 30)
    refused(bag, f"announces {1 << 30} bytes uncompressed, more than the {bagcheck.MAX_CHUNK_BYTES}")


def test_a_chunk_inflating_past_what_it_announces_is_refused_not_inflated(tmp_path):
    bag = zstd_bag(tmp_path)
    set_chunk_size(bag, 1000)
    refused(bag, "zstd chunk inflates beyond the 1000 bytes its header announces")


def test_the_bounded_decompressor_stops_a_1_gib_bomb_at_the_announced_size():
    import resource
    try:
        from compression import zstd
    except ImportError:
        from backports import zstd
    comp = zstd.ZstdCompressor()
    block = bytes(1 << 20)
    bomb = b"".join(comp.compress(block) for _ in range(1024)) + comp.flush()
    assert len(bomb) < 100_000                  # 1 GiB of zeros in tens of kB
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    with pytest.raises(ValueError, match="inflates beyond the 39000 bytes"):
        bagcheck.DECOMPRESSORS["zstd"](bomb, 39_000)
    with pytest.raises(ValueError, match="more than the"):
        bagcheck.DECOMPRESSORS["zstd"](bomb, 1 << 30)
    grown_kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before
    assert grown_kib < 64 * 1024                # nowhere near the 1 GiB it would inflate to


# ------------------------------------------------------------------ message types: looked up, never imported
def test_a_type_outside_the_installed_interfaces_is_never_imported(tmp_path):
    from irldc_ros.bagio import message_class
    for msgtype in ("this/msg/Zen", "os/path/join", "subprocess/msg/Popen", "std_msgs/msg/__builtins__"):
        with pytest.raises(ValueError, match="not a type of the installed ROS interface packages"):
            message_class(msgtype)
    assert message_class("std_msgs/msg/Int32MultiArray").__name__ == "Int32MultiArray"


def test_the_player_skips_a_topic_naming_this_msg_zen_in_one_line_and_plays_the_rest(tmp_path, ros_domain):
    import subprocess
    bag = sqlite_bag(tmp_path, "UPDATE topics SET type = 'this/msg/Zen' WHERE name = '/irldc/mode'")
    edit_metadata(bag, lambda m: [t["topic_metadata"].update(type="this/msg/Zen")
                                  for t in m["topics_with_message_count"]
                                  if t["topic_metadata"]["name"] == "/irldc/mode"])
    proc = subprocess.run([executable("player"), str(bag), "--as-fast-as-possible", "--no-progress"],
                          capture_output=True, text=True, timeout=60)
    assert "Beautiful is better than ugly" not in proc.stdout + proc.stderr
    assert proc.returncode == 0 and "Traceback" not in proc.stderr, proc.stderr
    lines = [line for line in proc.stderr.strip().splitlines() if "[INFO]" not in line]
    assert lines == ["player: skipping /irldc/mode: its type this/msg/Zen is not installed here"]
    modes = sum(m.topic == "/irldc/mode" for m in open_bag(bag).messages)
    assert f"played {len(open_bag(bag).messages) - modes} messages on 5 topics, 1 skipped" in proc.stderr


def first_chunk(data):
    """``(start, end)`` of the first chunk record's uncompressed records (an uncompressed MCAP)."""
    pos = 8
    while data[pos] != 0x06:
        pos += 9 + struct.unpack_from("<Q", data, pos + 1)[0]
    (n,) = struct.unpack_from("<I", data, pos + 9 + 28)
    assert data[pos + 9 + 32:pos + 9 + 32 + n] == b""          # no compression
    begin = pos + 9 + 32 + 8
    (size,) = struct.unpack_from("<Q", data, begin - 8)
    return pos, begin, begin + size


@pytest.mark.parametrize("finished", [True, False])
def test_a_byte_flipped_in_a_recorded_chunk_is_refused_by_its_crc(tmp_path, finished):
    """The writer computes every chunk's CRC-32 (as Jazzy's does), so a record damaged on disk is refused, not
    replayed as other experience: in a closed bag and in an unfinished one."""
    bag = copy(tmp_path)
    path = storage_file(bag)
    data = bytearray(path.read_bytes())
    chunk, begin, end = first_chunk(data)
    assert struct.unpack_from("<I", data, chunk + 9 + 24)[0] == zlib.crc32(data[begin:end]) != 0
    if not finished:                                    # the recorder killed after this chunk
        data = data[:end]
        edit_metadata(bag, lambda info: info.update(message_count=0))
    data[end - 3] ^= 0x01                               # inside the chunk's last message
    path.write_bytes(bytes(data))
    refused(bag, "grid_short.mcap is corrupt: the chunk of messages from t=\\d+ ns fails its CRC-32")


def test_a_chunk_whose_record_lies_about_its_length_is_refused_not_half_read(tmp_path):
    """A chunk without CRC (0: not computed, as rosbags' writer leaves it) whose first record (made one of an
    opcode readers skip) has a length that runs past the chunk: its messages are lost, so the bag is refused."""
    bag = copy(tmp_path)
    path = storage_file(bag)
    data = bytearray(path.read_bytes())
    chunk, begin, end = first_chunk(data)
    struct.pack_into("<I", data, chunk + 9 + 24, 0)
    data[begin] = 0x7F
    struct.pack_into("<Q", data, begin + 1, end - begin)
    path.write_bytes(bytes(data))
    refused(bag, r"truncated: metadata.yaml lists 122 messages, the mcap file holds \d+ readable ones")
