"""Writing rosbag2 files of teaching sessions: a flushing writer whose files are those Jazzy writes.

A teaching session costs a person's time, so its recording must survive the recorder being killed
(ARCHITECTURE.md, "Durability"). Every :meth:`SessionBagWriter.flush` puts everything written so far
into the file, and a full flush (``sync=True``) also fsyncs it and rewrites ``metadata.yaml`` to list
exactly what is on disk:

- MCAP, written with Foxglove's ``mcap`` writer (``mcap.writer.Writer``): its ``flush()`` closes the
  pending chunk (with its CRC-32 and message index). Until :meth:`~SessionBagWriter.close` writes the
  summary and footer the file is an *unfinished* MCAP; :func:`irldc_ros.bag_read.open_bag` reads it to
  its last whole chunk, and ``mcap recover`` (foxglove/mcap) rewrites it as a finished one.
- sqlite3, written with Python's ``sqlite3`` in the tables of Jazzy's ``rosbag2_storage_sqlite3``
  (``schema``, ``metadata``, ``topics``, ``message_definitions``, ``messages``): the open transaction
  is committed.

The metadata is version 9 (rosbag2 on Jazzy): per topic the offered QoS profiles (one per publisher,
:mod:`irldc_ros.bag_qos`) and the RIHS01 type hash of the Jazzy interfaces, a non-empty ``custom_data``
(yaml-cpp's map conversion rejects an empty ``~``). An MCAP channel carries ``offered_qos_profiles``
and ``topic_type_hash`` as Jazzy's plugin writes them, registered with its first message (so no chunk is
without messages: the C++ mcap reader v1.3.0 of Jazzy before rosbag2 0.26.8 refuses time-ordered reads
of a message-less chunk); the ``rosbag2`` metadata record (MCAP) or ``metadata`` table (sqlite3) holds
the final ``metadata.yaml`` itself, ``ros_distro: jazzy`` as in the sqlite3 ``schema`` table.
"""

from __future__ import annotations

import os
import sqlite3
import time
from pathlib import Path
from typing import Dict, List

import yaml
from mcap.writer import CompressionType, Writer as McapFileWriter
from rosbags.interfaces import Qos

from irldc_core.failures import write_failed

from . import bag_qos
from .bag_common import BagError, typestore

STORAGES = ("mcap", "sqlite3")
METADATA_VERSION = 9
ROS_DISTRO = "jazzy"
SQLITE_SCHEMA_VERSION = 4
SQLITE_TABLES = (      # rosbag2_storage_sqlite3 of Jazzy, SqliteStorage::initialize()
    "CREATE TABLE schema(schema_version INTEGER PRIMARY KEY,ros_distro TEXT NOT NULL);",
    "CREATE TABLE metadata(id INTEGER PRIMARY KEY,metadata_version INTEGER NOT NULL,metadata TEXT NOT NULL);",
    "CREATE TABLE topics(id INTEGER PRIMARY KEY,name TEXT NOT NULL,type TEXT NOT NULL,serialization_format TEXT "
    "NOT NULL,offered_qos_profiles TEXT NOT NULL,type_description_hash TEXT NOT NULL);",
    "CREATE TABLE message_definitions(id INTEGER PRIMARY KEY,topic_type TEXT NOT NULL,encoding TEXT NOT NULL,"
    "encoded_message_definition TEXT NOT NULL,type_description_hash TEXT NOT NULL);",
    "CREATE TABLE messages(id INTEGER PRIMARY KEY,topic_id INTEGER NOT NULL,timestamp INTEGER NOT NULL, "
    "data BLOB NOT NULL);",
    "CREATE INDEX timestamp_idx ON messages (timestamp ASC);",
)


def yaml_text(doc):
    dumper = getattr(yaml, "CSafeDumper", yaml.SafeDumper)     # libyaml: 100× faster than pure Python
    return yaml.dump(doc, Dumper=dumper, sort_keys=False)


class _McapStorage:
    """One MCAP file through ``mcap.writer.Writer``: uncompressed chunks with CRCs, the ros2 profile."""

    def __init__(self, path: Path):
        self.file = open(path, "xb")
        self.writer = McapFileWriter(self.file, compression=CompressionType.NONE, enable_crcs=True)
        self.writer.start(profile="ros2", library="irldc_ros recorder (mcap python)")
        self.schemas: Dict[str, int] = {}
        self.channels: Dict[str, int] = {}
        self.topics: Dict[str, tuple] = {}

    def add_topic(self, topic, msgtype, offers, digest):
        self.topics[topic] = (msgtype, offers, digest)

    def set_offers(self, topic, offers):
        msgtype, _, digest = self.topics[topic]
        self.topics[topic] = (msgtype, offers, digest)

    def _channel(self, topic):
        msgtype, offers, digest = self.topics[topic]
        if msgtype not in self.schemas:
            text, _ = typestore().generate_msgdef(msgtype, ros_version=2)
            self.schemas[msgtype] = self.writer.register_schema(msgtype, "ros2msg", text.encode())
        cid = self.channels[topic] = self.writer.register_channel(
            topic, "cdr", self.schemas[msgtype],
            {"offered_qos_profiles": yaml_text(bag_qos.dump_offers(offers)), "topic_type_hash": digest})
        return cid

    def write(self, topic, t_ns, raw, publish_ns):
        cid = self.channels.get(topic) or self._channel(topic)
        self.writer.add_message(cid, log_time=t_ns, data=raw, publish_time=publish_ns)

    def commit(self):
        self.writer.flush()

    def sync(self):
        os.fsync(self.file.fileno())

    def close(self, metadata_text):
        self.writer.add_metadata("rosbag2", {"serialized_metadata": metadata_text})
        self.writer.finish()
        self.file.close()


class _Sqlite3Storage:
    """One sqlite3 file in Jazzy's tables; a rollback journal (a killed recorder leaves the last commit)."""

    def __init__(self, path: Path):
        if path.exists():
            raise FileExistsError(f"{path} exists")
        self.conn = sqlite3.connect(path)
        for statement in SQLITE_TABLES:
            self.conn.execute(statement)
        self.conn.execute("INSERT INTO schema (schema_version, ros_distro) VALUES (?, ?)",
                          (SQLITE_SCHEMA_VERSION, ROS_DISTRO))
        self.conn.commit()
        self.ids: Dict[str, int] = {}
        self.defined = set()

    def add_topic(self, topic, msgtype, offers, digest):
        cur = self.conn.execute(
            "INSERT INTO topics (name, type, serialization_format, offered_qos_profiles, type_description_hash) "
            "VALUES (?, ?, ?, ?, ?)", (topic, msgtype, "cdr", yaml_text(bag_qos.dump_offers(offers)), digest))
        self.ids[topic] = cur.lastrowid
        if msgtype not in self.defined:
            text, _ = typestore().generate_msgdef(msgtype, ros_version=2)
            self.conn.execute("INSERT INTO message_definitions (topic_type, encoding, encoded_message_definition, "
                              "type_description_hash) VALUES (?, ?, ?, ?)", (msgtype, "ros2msg", text, digest))
            self.defined.add(msgtype)

    def set_offers(self, topic, offers):
        self.conn.execute("UPDATE topics SET offered_qos_profiles = ? WHERE id = ?",
                          (yaml_text(bag_qos.dump_offers(offers)), self.ids[topic]))

    def write(self, topic, t_ns, raw, publish_ns):
        self.conn.execute("INSERT INTO messages (timestamp, topic_id, data) VALUES (?, ?, ?)",
                          (t_ns, self.ids[topic], raw))

    def commit(self):
        self.conn.commit()

    def sync(self):
        pass                        # sqlite3 fsyncs at commit (synchronous=FULL)

    def close(self, metadata_text):
        self.conn.execute("INSERT INTO metadata (metadata_version, metadata) VALUES (?, ?)",
                          (METADATA_VERSION, metadata_text))
        self.conn.commit()
        self.conn.close()


class SessionBagWriter:
    """A rosbag2 writer that can :meth:`flush`: what was written survives a crash.

    ``storage``: ``"mcap"`` (the Jazzy default) or ``"sqlite3"``. Topics are added with :meth:`add_topic`
    (fully qualified name, type, offered QoS), messages written as serialised CDR with a receive time in
    nanoseconds.
    """

    def __init__(self, path, storage="mcap", *, custom_data=None):
        if storage not in STORAGES:
            raise BagError(path, f"storage must be one of {', '.join(STORAGES)}, got {storage!r}")
        self.path = Path(path)
        self.storage = storage
        self._custom = {"recorded_by": "irldc_ros recorder", **(custom_data or {})}
        try:
            self.path.mkdir(parents=True, exist_ok=False)
        except FileExistsError:
            raise BagError(path, "cannot create the bag: it exists already") from None
        except OSError as exc:
            raise BagError(path, f"cannot create the bag: {exc.strerror or exc}") from None
        try:
            self._store = (_McapStorage if storage == "mcap" else _Sqlite3Storage)(self.path / self._file_name())
        except (OSError, sqlite3.Error) as exc:
            raise BagError(path, f"cannot create the bag: {exc}") from None
        self._types: Dict[str, str] = {}
        self._digests: Dict[str, str] = {}
        self._qos: Dict[str, List[Qos]] = {}
        self._counts: Dict[str, int] = {}
        self._flushed: Dict[str, int] = {}
        self._t_min, self._t_max = None, None
        self._flushed_span = (None, None)
        self._dirty = False
        self._synced = True
        self.closed = False
        self._write_metadata(self._metadata(self._flushed, (None, None), finished=False))

    @property
    def topics(self):
        return tuple(self._types)

    def message_count(self, topic=None):
        return sum(self._counts.values()) if topic is None else self._counts.get(topic, 0)

    def add_topic(self, topic: str, msgtype: str, qos):
        """Add a topic (fully qualified name, ``pkg/msg/Type``, its offered QoS: one profile as
        :func:`~irldc_ros.bag_qos.bag_qos` gives it, or a list of them, one per publisher)."""
        if topic in self._types:
            return
        offers = list(qos) if isinstance(qos, (list, tuple)) and not isinstance(qos, Qos) else [qos]
        self._types[topic] = msgtype
        self._digests[topic] = typestore().hash_rihs01(msgtype)
        self._qos[topic] = offers
        self._counts[topic] = 0
        self._guard(self._store.add_topic, topic, msgtype, offers, self._digests[topic])
        self._dirty = True

    def set_offers(self, topic: str, offers):
        """The profiles the topic's publishers offered (one per publisher), as found so far."""
        offers = list(offers)
        if self.closed or offers == self._qos[topic]:
            return
        self._qos[topic] = offers
        self._guard(self._store.set_offers, topic, offers)
        self._dirty, self._synced = True, False

    def offers(self, topic):
        return list(self._qos.get(topic, ()))

    def _failed(self, exc, name=None):
        """A write that failed (a full disk, the folder gone): the bag is left as it was last flushed (readable to
        that point, ``metadata.yaml`` listing it) and written no more; the one-line error naming the file."""
        self.closed = True
        if not isinstance(exc, OSError):        # sqlite3's "database or disk is full"
            exc = OSError(None, str(exc))
        return write_failed(self.path / (name or self._file_name()), exc, "cannot write the bag",
                            "it stays readable up to its last flush")

    def _guard(self, call, *args):
        try:
            return call(*args)
        except (OSError, sqlite3.Error) as exc:
            raise self._failed(exc) from None

    def _file_name(self):
        return f"{self.path.name}.{'mcap' if self.storage == 'mcap' else 'db3'}"

    def write(self, topic: str, t_ns: int, raw: bytes, publish_ns=None):
        t_ns = int(t_ns)
        self._guard(self._store.write, topic, t_ns, bytes(raw), t_ns if publish_ns is None else int(publish_ns))
        self._counts[topic] += 1
        self._t_min = t_ns if self._t_min is None else min(self._t_min, t_ns)
        self._t_max = t_ns if self._t_max is None else max(self._t_max, t_ns)
        self._dirty = True

    def flush(self, sync=True):
        """Everything written so far to the file.

        ``sync=False`` hands the data to the operating system: it survives the process being
        killed. ``sync=True`` also fsyncs it (it survives a power cut) and rewrites
        ``metadata.yaml`` to list exactly what is on disk; that costs milliseconds.
        """
        if self.closed:
            return
        if self._dirty:
            self._guard(self._store.commit)
            self._flushed = dict(self._counts)
            self._flushed_span = (self._t_min, self._t_max)
            self._dirty = False
            self._synced = False
        if sync and not self._synced:
            self._guard(self._store.sync)
            self._write_metadata(self._metadata(self._flushed, self._flushed_span, finished=False))
            self._synced = True

    def close(self):
        if self.closed:
            return
        info = self._metadata(self._counts, (self._t_min, self._t_max), finished=True)
        # The storage's own copy of the metadata (MCAP metadata record, sqlite3 metadata table) is metadata.yaml's.
        self._guard(self._store.close, yaml_text(info).strip())
        self.closed = True
        self._write_metadata(info)

    def _metadata(self, counts, span, *, finished):
        start, end = span
        duration = 0 if start is None else end - start
        start = start if start is not None else time.time_ns()
        total = sum(counts.values())
        name = self._file_name()
        custom = dict(self._custom, recording="finished" if finished else "in progress")
        return {
            "version": METADATA_VERSION,
            "storage_identifier": self.storage,
            "duration": {"nanoseconds": duration},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": total,
            "topics_with_message_count": [
                {"topic_metadata": {"name": topic, "type": msgtype, "serialization_format": "cdr",
                                    "offered_qos_profiles": bag_qos.dump_offers(self._qos[topic]),
                                    "type_description_hash": self._digests[topic]},
                 "message_count": counts.get(topic, 0)}
                for topic, msgtype in self._types.items()],
            "compression_format": "",
            "compression_mode": "",
            "relative_file_paths": [name],
            "files": [{"path": name, "starting_time": {"nanoseconds_since_epoch": start},
                       "duration": {"nanoseconds": duration}, "message_count": total}],
            "custom_data": custom,
            "ros_distro": ROS_DISTRO,
        }

    def _write_metadata(self, info):
        meta = self.path / "metadata.yaml"
        tmp = meta.with_suffix(".yaml.tmp")
        try:
            tmp.write_text(yaml_text({"rosbag2_bagfile_information": info}), "utf8")
            os.replace(tmp, meta)
        except OSError as exc:          # metadata.yaml stays the last one written (replaced whole, or not at all)
            try:
                tmp.unlink()
            except OSError:
                pass
            raise self._failed(exc, "metadata.yaml") from None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False
