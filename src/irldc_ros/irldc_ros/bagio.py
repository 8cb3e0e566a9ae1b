"""rosbag2 files of teaching sessions: the topic table, a flushing writer, a strict reader.

A teaching session costs a person's time, so its recording must survive the
recorder being killed (ARCHITECTURE.md, "Durability"). :class:`SessionBagWriter`
wraps ``rosbags.rosbag2.Writer``; every :meth:`~SessionBagWriter.flush` puts
everything written so far into the file, and a full flush (``sync=True``) also
fsyncs it and rewrites ``metadata.yaml`` to list exactly what is on disk:

- MCAP: the pending chunk is closed and written (its message index after it).
  Until :meth:`~SessionBagWriter.close` writes the summary and footer, the file
  is an *unfinished* MCAP: :func:`open_bag` here reads it by scanning its
  complete records, and the ``mcap recover`` tool (foxglove/mcap) rewrites it
  as a finished one for other readers.
- sqlite3: the open transaction is committed.

:func:`open_bag` reads a bag whole and strictly: every problem is a
:class:`BagError` whose message names the bag and the problem, never a traceback.
A bag that holds fewer messages than its ``metadata.yaml`` lists is *truncated*;
an unfinished one may hold more (those written after the last full flush).

The metadata is version 9 (rosbag2 on Jazzy) with the contract's offered QoS per
topic, the RIHS01 type hashes of the Jazzy interfaces and a non-empty
``custom_data`` (yaml-cpp's map conversion rejects an empty ``~``). The storage
file is what Jazzy's own plugins write: the MCAP's channels carry
``offered_qos_profiles`` and ``topic_type_hash``, no chunk is without messages
(schemas and channels written before the first message stand outside chunks:
a message-less chunk has no message index, and the C++ mcap reader v1.3.0 of
Jazzy before rosbag2 0.26.8 then refuses time-ordered reads), and the
``rosbag2`` metadata record (MCAP) or ``metadata`` table (sqlite3) holds the
final ``metadata.yaml`` itself, ``ros_distro: jazzy`` as in the sqlite3
``schema`` table.
"""

from __future__ import annotations

import os
import sqlite3
import struct
import tempfile
import time
from binascii import crc32
from collections import defaultdict
from io import BytesIO
from pathlib import Path
from typing import Dict, List, NamedTuple, Optional, Tuple

import yaml

from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy,
                       qos_profile_sensor_data)
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2 import Reader, ReaderError, StoragePlugin, Writer, WriterError
from rosbags.rosbag2.metadata import dump_qos_v9, parse_qos
from rosbags.rosbag2.storage_mcap import Channel, McapWriter, PendingChunk, write_channel, write_string
from rosbags.rosbag2.storage_sqlite3 import Sqlite3Writer
from rosbags.typesys import Stores, get_typestore

from irldc_core.failures import write_failed
from irldc_ros_base import topics

from . import bagcheck

STORAGES = ("mcap", "sqlite3")
METADATA_VERSION = 9
ROS_DISTRO = "jazzy"


class TopicSpec(NamedTuple):
    name: str          # relative, as in ARCHITECTURE.md
    msgtype: str       # rosbag2 spelling: pkg/msg/Type
    qos: object        # the contract's rclpy QoSProfile (or a depth)


def _spec(topic: topics.Topic) -> TopicSpec:
    return TopicSpec(topic.name, topics.msgtype_of(topic.type), topic.qos)


# ARCHITECTURE.md, "Topics": what a session bag holds, with the contract's types and QoS
# (taken from irldc_ros_base.topics, the one definition the nodes use).
SESSION_TOPICS: Tuple[TopicSpec, ...] = tuple(_spec(t) for t in topics.ALL if t is not topics.DIAGNOSTICS)
CAMERA_TOPICS: Tuple[TopicSpec, ...] = (
    TopicSpec("overhead_camera/image_raw", "sensor_msgs/msg/Image", qos_profile_sensor_data),
    TopicSpec("overhead_camera/camera_info", "sensor_msgs/msg/CameraInfo", qos_profile_sensor_data),
)
CONTRACT: Dict[str, TopicSpec] = {t.name: t for t in SESSION_TOPICS + CAMERA_TOPICS}


class BagError(ValueError):
    """A bag that cannot be written or read as a session (bad input: a ValueError); ``str()`` is ``"<bag>: <problem>"``."""

    def __init__(self, path, problem):
        self.path, self.problem = str(path), problem
        super().__init__(f"{self.path}: {problem}")


def relative_name(topic: str, namespace: str = "/") -> Optional[str]:
    """``/robot1/irldc/experience`` in namespace ``/robot1`` → ``irldc/experience`` (else None)."""
    ns = "/" + namespace.strip("/")
    prefix = "/" if ns == "/" else ns + "/"
    return topic[len(prefix):] if topic.startswith(prefix) else None


def bag_qos(profile) -> Qos:
    """An rclpy QoS profile (or a keep-last depth) as rosbag2 stores it in ``offered_qos_profiles``."""
    if isinstance(profile, int):
        profile = QoSProfile(depth=profile)
    keep_all = profile.history == HistoryPolicy.KEEP_ALL
    zero = QosTime(0, 0)          # 0 s = the RMW default (infinite) deadline, lifespan and lease
    return Qos(QosHistory.KEEP_ALL if keep_all else QosHistory.KEEP_LAST, 0 if keep_all else profile.depth,
               QosReliability.BEST_EFFORT if profile.reliability == ReliabilityPolicy.BEST_EFFORT
               else QosReliability.RELIABLE,
               QosDurability.TRANSIENT_LOCAL if profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
               else QosDurability.VOLATILE,
               zero, zero, QosLiveliness.AUTOMATIC, zero, False)


def rclpy_qos(qos: Qos):
    """A stored QoS (of a topic outside the contract) as an rclpy profile."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_ALL if qos.history == QosHistory.KEEP_ALL else HistoryPolicy.KEEP_LAST,
        depth=max(1, qos.depth),
        reliability=(ReliabilityPolicy.BEST_EFFORT if qos.reliability == QosReliability.BEST_EFFORT
                     else ReliabilityPolicy.RELIABLE),
        durability=(DurabilityPolicy.TRANSIENT_LOCAL if qos.durability == QosDurability.TRANSIENT_LOCAL
                    else DurabilityPolicy.VOLATILE))


def typestore():
    """The Jazzy interface definitions (message definitions, RIHS01 hashes, CDR)."""
    return get_typestore(Stores.ROS2_JAZZY)


def message_class(msgtype: str):
    """The rclpy message class of ``pkg/msg/Type``: only a type of the installed interface packages, looked up
    (:func:`irldc_ros.bagcheck.message_class`), never imported by a name from a bag; ValueError otherwise."""
    return bagcheck.message_class(msgtype)


# ---------------------------------------------------------------------- writing
class _JazzyMcapStorage(McapWriter):
    """rosbags' MCAP storage, writing what Jazzy's rosbag2_storage_mcap writes (see the module doc)."""

    def add_connection(self, connection, offered_qos_profiles):
        metadata = BytesIO()
        for key, value in (("offered_qos_profiles", offered_qos_profiles), ("topic_type_hash", connection.digest)):
            write_string(metadata, key)
            write_string(metadata, value)
        self.channels.append(Channel(connection.id, connection.msgtype, connection.topic,
                                     connection.ext.serialization_format, metadata.getvalue()))
        self.channel_stats[connection.id] = 0
        write_channel(self.chunk.bio, self.channels[-1], self.schemas)

    def close_chunk(self):
        if self.chunk.msgs:
            # rosbags writes the chunk's CRC as 0 ("not computed"); Jazzy's writer computes it, and a reader then
            # refuses a damaged chunk: the CRC-32 of the uncompressed records, after opcode, length and
            # start, end and uncompressed size (MCAP spec, Chunk record)
            crc, start = crc32(self.chunk.bio.getbuffer()), self.bio.tell()
            super().close_chunk()
            end = self.bio.tell()
            self.bio.seek(start + 1 + 8 + 3 * 8)
            self.bio.write(struct.pack("<I", crc))
            self.bio.seek(end)
            return
        # Only schema and channel records so far: write them as they are, outside any chunk.
        self.bio.write(self.chunk.bio.getbuffer())
        self.chunk = PendingChunk(2**63 - 1, 0, BytesIO(), defaultdict(list))


class _JazzySqlite3Storage(Sqlite3Writer):
    SQLITE_SCHEMA = Sqlite3Writer.SQLITE_SCHEMA.replace("VALUES (4, 'rosbags')", f"VALUES (4, '{ROS_DISTRO}')")
    assert f"'{ROS_DISTRO}'" in SQLITE_SCHEMA, "rosbags changed its sqlite3 schema"


class _JazzyWriter(Writer):
    STORAGE_PLUGINS = {**Writer.STORAGE_PLUGINS, StoragePlugin.MCAP: _JazzyMcapStorage,
                       StoragePlugin.SQLITE3: _JazzySqlite3Storage}


class SessionBagWriter:
    """A rosbag2 writer that can :meth:`flush`: what was written survives a crash.

    ``storage``: ``"mcap"`` (the Jazzy default) or ``"sqlite3"``. Topics are added
    with :meth:`add_topic` (fully qualified name, type, offered QoS), messages
    written as serialised CDR with a receive time in nanoseconds.
    """

    def __init__(self, path, storage="mcap", *, custom_data=None):
        if storage not in STORAGES:
            raise BagError(path, f"storage must be one of {', '.join(STORAGES)}, got {storage!r}")
        self.path = Path(path)
        self.storage = storage
        self._store = typestore()
        self._custom = {"recorded_by": "irldc_ros recorder", **(custom_data or {})}
        plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
        try:
            self._writer = _JazzyWriter(self.path, version=METADATA_VERSION, storage_plugin=plugin)
            self._writer.open()
        except (WriterError, OSError) as exc:
            raise BagError(path, f"cannot create the bag: {exc}") from None
        self._conns: Dict[str, object] = {}
        self._qos: Dict[str, Qos] = {}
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
        return tuple(self._conns)

    def message_count(self, topic=None):
        return sum(self._counts.values()) if topic is None else self._counts.get(topic, 0)

    def add_topic(self, topic: str, msgtype: str, qos: Qos):
        """Add a topic (fully qualified name, ``pkg/msg/Type``, its offered QoS as :func:`bag_qos` gives it)."""
        if topic in self._conns:
            return
        self._conns[topic] = self._writer.add_connection(
            topic, msgtype, typestore=self._store, offered_qos_profiles=[qos])
        self._qos[topic] = qos
        self._counts[topic] = 0
        self._dirty = True

    def _failed(self, exc, name=None):
        """A write that failed (a full disk, the folder gone): the bag is left as it was last flushed (readable to
        that point, ``metadata.yaml`` listing it) and written no more; the one-line error naming the file."""
        self.closed = True
        if not isinstance(exc, OSError):        # sqlite3's "database or disk is full"
            exc = OSError(None, str(exc))
        return write_failed(self.path / (name or self._file_name()), exc, "cannot write the bag",
                            "it stays readable up to its last flush")

    def _file_name(self):
        return f"{self.path.name}.{'mcap' if self.storage == 'mcap' else 'db3'}"

    def write(self, topic: str, t_ns: int, raw: bytes):
        try:
            self._writer.write(self._conns[topic], int(t_ns), bytes(raw))
        except (OSError, sqlite3.Error) as exc:
            raise self._failed(exc) from None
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
        try:
            self._flush(sync)
        except (OSError, sqlite3.Error) as exc:
            raise self._failed(exc) from None

    def _flush(self, sync):
        storage = self._writer.storage
        if self._dirty:
            if self.storage == "mcap":
                # rosbags keeps the current chunk in memory until it reaches 1 MiB; closing it
                # early writes it (and its message index) to the file as complete records
                # (without messages yet: its schemas and channels, outside chunks).
                if storage.chunk.bio.tell():
                    storage.close_chunk()
                storage.bio.flush()
            else:
                storage.conn.commit()
            self._flushed = dict(self._counts)
            self._flushed_span = (self._t_min, self._t_max)
            self._dirty = False
            self._synced = False
        if sync and not self._synced:
            if self.storage == "mcap":
                os.fsync(storage.bio.fileno())
            self._write_metadata(self._metadata(self._flushed, self._flushed_span, finished=False))
            self._synced = True

    def close(self):
        if self.closed:
            return
        info = self._metadata(self._counts, (self._t_min, self._t_max), finished=True)
        # The storage's own copy of the metadata (MCAP metadata record, sqlite3 metadata table) is
        # metadata.yaml's; rosbags' Writer.close would embed its own (ros_distro: rosbags).
        try:
            self._writer.storage.close(METADATA_VERSION, _yaml(info).strip())   # summary, footer / final commit
        except (OSError, sqlite3.Error) as exc:
            raise self._failed(exc) from None
        self._writer.storage = None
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
                {"topic_metadata": {"name": topic, "type": conn.msgtype, "serialization_format": "cdr",
                                    "offered_qos_profiles": dump_qos_v9([self._qos[topic]]),
                                    "type_description_hash": conn.digest},
                 "message_count": counts.get(topic, 0)}
                for topic, conn in self._conns.items()],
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
            tmp.write_text(_yaml({"rosbag2_bagfile_information": info}), "utf8")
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


def _yaml(doc):
    dumper = getattr(yaml, "CSafeDumper", yaml.SafeDumper)     # libyaml: 100× faster than pure Python
    return yaml.dump(doc, Dumper=dumper, sort_keys=False)


# ---------------------------------------------------------------------- reading
bagcheck.install_decompression_limits()     # rosbags' MCAP reader inflates chunks within bounds
class BagMessage(NamedTuple):
    topic: str
    msgtype: str
    t_ns: int
    raw: bytes


class BagContents(NamedTuple):
    path: str
    storage: str
    topics: Dict[str, str]            # topic -> msgtype
    qos: Dict[str, List[Qos]]         # topic -> offered QoS profiles
    messages: List[BagMessage]        # in time order
    finished: bool                    # False: the recorder did not close it (killed); read up to its last flush
    metadata_count: int


def open_bag(path) -> BagContents:
    """All messages of a rosbag2 directory, in time order; :class:`BagError` on any problem.

    Reading is bounded (:mod:`irldc_ros.bagcheck`): regular files only, size limits, capped chunk
    decompression, a time limit on sqlite3, metadata validated field by field.
    """
    path = Path(path)
    if not path.is_dir():
        raise BagError(path, "no such bag directory" if not path.exists() else "not a rosbag2 directory")
    try:
        with bagcheck.decompression_budget():
            return _open_bag(path)
    except bagcheck.Refused as exc:
        raise BagError(path, str(exc)) from None
    except (RecursionError, MemoryError) as exc:
        raise BagError(path, f"unreadable: {'nested too deeply' if isinstance(exc, RecursionError) else 'too large'}"
                       ) from None


def _open_bag(path):
    meta = _read_metadata(path)
    storage = meta["storage_identifier"]
    data_path = path / Path(meta["relative_file_paths"][0]).name
    listed = {t["topic_metadata"]["name"]: t["topic_metadata"]["type"] for t in meta["topics_with_message_count"]}
    qos = {t["topic_metadata"]["name"]: _parse_qos(path, t["topic_metadata"])
           for t in meta["topics_with_message_count"]}
    expected = meta["message_count"]
    finished = (meta.get("custom_data") or {}).get("recording") != "in progress"
    size = bagcheck.regular_file(data_path, f"storage file {data_path.name}").st_size
    journal = Path(f"{data_path}-journal")
    if storage == "sqlite3" and os.path.lexists(journal):
        # Killed mid-transaction: the committed part is what a rollback of the journal leaves.
        topics, messages = _read_sqlite_with_journal(path, data_path, size)
        finished = False
    elif storage == "sqlite3":
        topics, messages = _read_sqlite(path, data_path)
    else:
        try:
            topics, messages = _read_with_rosbags(path)
        except bagcheck.Refused:
            raise
        except (ReaderError, OSError, ValueError, KeyError, IndexError, struct.error) as exc:
            if not (storage == "mcap" and isinstance(exc, ReaderError) and _unclosed_mcap(data_path)):
                raise BagError(path, f"unreadable {storage} storage: {_why(exc)}") from None
            # An MCAP without summary and footer: its recorder never closed it. Read its complete records.
            topics, messages = _scan_unfinished_mcap(path, data_path)
            finished = False
        except Exception as exc:    # apsw and zstd have their own exception types for a corrupt file
            raise BagError(path, f"unreadable {storage} storage: {_why(exc)}") from None
    if len(messages) < expected:
        raise BagError(path, f"truncated: metadata.yaml lists {expected} messages, the {storage} file holds "
                             f"{len(messages)} readable ones")
    for topic, msgtype in listed.items():
        topics.setdefault(topic, msgtype)
    messages.sort(key=lambda m: m.t_ns)
    return BagContents(str(path), storage, topics, qos, messages, finished, expected)


def _why(exc):
    """What a reader's exception says about the file: its message, or for a bare internal error (a KeyError
    naming a field, a MemoryError from a length that lies) that the file is likely corrupt."""
    text = str(exc)
    if (type(exc) in (ReaderError, ValueError) or isinstance(exc, OSError)) and text:
        return text
    return f"corrupt file? ({type(exc).__name__}{': ' + text if text else ''})"


def _read_with_rosbags(path):
    with Reader(path) as reader:
        topics = {c.topic: c.msgtype for c in reader.connections}
        messages = [BagMessage(c.topic, c.msgtype, t, bytes(raw)) for c, t, raw in reader.messages()]
    return topics, messages


def _parse_qos(path, topic_metadata):
    try:
        return parse_qos(topic_metadata.get("offered_qos_profiles") or [])
    except (KeyError, TypeError, ValueError, AttributeError):
        raise BagError(path, f"metadata.yaml: bad offered_qos_profiles for {topic_metadata['name']}") from None


def _read_metadata(path):
    """``metadata.yaml`` read (a regular file, bounded) and validated by :func:`bagcheck.validate_metadata`."""
    meta_path = path / "metadata.yaml"
    if not os.path.lexists(meta_path):
        raise BagError(path, "not a rosbag2 directory (no metadata.yaml)")
    meta = bagcheck.parse_metadata(bagcheck.read_metadata_bytes(meta_path))
    bagcheck.regular_file(path / Path(meta["relative_file_paths"][0]).name,
                          f"storage file {Path(meta['relative_file_paths'][0]).name}")
    return meta


# MCAP opcodes (https://mcap.dev/spec): the records a ros2 MCAP holds.
_HEADER, _FOOTER, _SCHEMA, _CHANNEL, _MESSAGE, _CHUNK, _DATA_END = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06, 0x0F
_MAGIC = b"\x89MCAP0\r\n"


def _unclosed_mcap(data_path):
    """An MCAP file its writer never closed: the magic at its start, not at its end (no footer)."""
    with open(data_path, "rb") as f:
        head = f.read(len(_MAGIC))
        size = f.seek(0, os.SEEK_END)
        f.seek(max(size - len(_MAGIC), len(_MAGIC)))
        return head == _MAGIC and f.read() != _MAGIC


def _scan_unfinished_mcap(bag, data_path):
    """Schemas, channels and messages of the *complete* records of an MCAP file, in file order."""
    buf = data_path.read_bytes()
    if not buf.startswith(_MAGIC):
        raise BagError(bag, f"{data_path.name} is not an MCAP file")
    schemas, channels, messages = {}, {}, []

    def records(b, pos, end):
        while pos + 9 <= end:
            op = b[pos]
            (length,) = struct.unpack_from("<Q", b, pos + 1)
            if pos + 9 + length > end:
                return                      # the record the kill interrupted
            yield op, pos + 9, pos + 9 + length
            pos += 9 + length

    def string(b, pos):
        (n,) = struct.unpack_from("<I", b, pos)
        return b[pos + 4:pos + 4 + n].decode("utf8"), pos + 4 + n

    def handle(op, start, stop):
        if op == _SCHEMA:
            (sid,) = struct.unpack_from("<H", buf, start)
            name, _ = string(buf, start + 2)
            schemas[sid] = name
        elif op == _CHANNEL:
            cid, sid = struct.unpack_from("<HH", buf, start)
            topic, _ = string(buf, start + 4)
            channels[cid] = (topic, schemas.get(sid, ""))
        elif op == _MESSAGE:
            cid, _seq, t_log = struct.unpack_from("<HIQ", buf, start)
            if cid in channels:
                topic, msgtype = channels[cid]
                messages.append(BagMessage(topic, msgtype, t_log, bytes(buf[start + 22:stop])))

    try:
        for op, start, stop in records(buf, len(_MAGIC), len(buf)):
            if op in (_FOOTER, _DATA_END):
                break
            if op == _CHUNK:
                compression, pos = string(buf, start + 28)
                (size,) = struct.unpack_from("<Q", buf, pos)
                if compression:
                    raise BagError(bag, f"unfinished MCAP with {compression!r} chunks cannot be recovered here")
                (crc,) = struct.unpack_from("<I", buf, start + 24)     # 0: not computed (rosbags' own writer)
                if crc and crc32(buf[pos + 8:pos + 8 + size]) != crc:
                    raise BagError(bag, f"{data_path.name} is corrupt: the chunk at byte {start - 9} fails its "
                                        "CRC-32 (damaged on disk?)")
                for inner in records(buf, pos + 8, pos + 8 + size):
                    handle(*inner)
            else:
                handle(op, start, stop)
    except (struct.error, UnicodeDecodeError) as exc:
        raise BagError(bag, f"{data_path.name} is corrupt: {exc}") from None
    return {t: m for t, m in channels.values()}, messages


def _read_sqlite_with_journal(bag, db_path, size):
    """A recording killed mid-transaction: roll back its hot journal on a copy and read that."""
    journal = Path(f"{db_path}-journal")
    with tempfile.TemporaryDirectory() as tmp:
        copy = Path(tmp) / db_path.name
        try:
            journal_size = bagcheck.regular_file(journal, journal.name).st_size
        except bagcheck.Refused:
            if os.path.lexists(journal):
                raise
            journal_size = None         # committed meanwhile
        bagcheck.check_room(tmp, size + (journal_size or 0))
        bagcheck.bounded_copy(db_path, copy, size)
        try:
            if journal_size is None:
                raise FileNotFoundError(journal)
            bagcheck.bounded_copy(journal, Path(f"{copy}-journal"), journal_size)
        except FileNotFoundError:
            # A live recorder committed meanwhile (the journal is gone): the database file
            # is consistent again, so read a fresh copy of it without a journal.
            size = bagcheck.regular_file(db_path, f"storage file {db_path.name}").st_size
            bagcheck.check_room(tmp, size)
            bagcheck.bounded_copy(db_path, copy, size)
        return _read_sqlite(bag, copy, read_only=False)


def _read_sqlite(bag, db_path, read_only=True):
    """Topics and messages of a sqlite3 storage file, read with bounds (:func:`bagcheck.read_sqlite`)."""
    try:
        topics, rows = bagcheck.read_sqlite(db_path, read_only=read_only)
    except sqlite3.Error as exc:
        raise BagError(bag, f"unreadable sqlite3 storage: {exc}") from None
    messages = [BagMessage(*topics[tid], t, data) for tid, t, data in rows if tid in topics]
    return {name: msgtype for name, msgtype in topics.values()}, messages


def deserialize(bag_path, message: BagMessage, store=None):
    """The message as a rosbags dataclass; :class:`BagError` if its bytes are not its type."""
    store = store or typestore()
    try:
        return store.deserialize_cdr(message.raw, message.msgtype)
    except Exception as exc:       # rosbags raises struct/index/value errors on bad CDR
        raise BagError(bag_path, f"a {message.msgtype} message on {message.topic} at t={message.t_ns} ns "
                                 f"does not deserialize: {type(exc).__name__}: {exc}") from None
