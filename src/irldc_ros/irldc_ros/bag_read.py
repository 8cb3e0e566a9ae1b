"""Reading rosbag2 files: the project's own and those ``ros2 bag record`` wrote, strictly and within bounds.

:func:`open_bag` reads a bag whole: a rosbag2 directory (metadata versions 4 to 9, one storage file or
several, in the order ``metadata.yaml`` lists them: a split bag) or a bare ``.mcap`` file, as
``ros2 bag play`` takes them. Every problem is a :class:`BagError` whose message names the bag and the
problem, never a traceback. A bag that holds fewer messages than its ``metadata.yaml`` lists is
*truncated*; an unfinished one (its recorder was killed) may hold more (those written after its last
full flush) and is read to its last whole record.

- MCAP is read with Foxglove's ``mcap`` (``StreamReader``: the records in file order, so an unfinished
  file reads to its last whole chunk; ``breakup_chunk`` with the chunk's CRC-32 checked). Chunks are
  inflated here within bounds (:mod:`irldc_ros.bagcheck`). Messages are kept whatever a channel's
  metadata says (rosbag2's Foxy-era QoS in a channel may differ from ``metadata.yaml``).
- sqlite3 is read by :func:`irldc_ros.bagcheck.read_sqlite` (plain tables only, a deadline), a hot
  journal rolled back on a copy.

Every topic is read, whatever its type: whether a type can be played is the player's question
(:func:`irldc_ros.bagcheck.message_class`).
"""

from __future__ import annotations

import os
import sqlite3
import struct
import tempfile
from pathlib import Path
from typing import Dict, List, NamedTuple

from mcap.exceptions import EndOfFile, InvalidMagic, McapError, RecordLengthLimitExceeded
from mcap.records import Channel, Chunk, DataEnd, Footer, Message, Metadata, Schema
from mcap.stream_reader import CRCValidationError, StreamReader, breakup_chunk
from rosbags.interfaces import Qos

from . import bag_qos, bagcheck
from .bag_common import BagError


class BagMessage(NamedTuple):
    topic: str
    msgtype: str
    t_ns: int
    raw: bytes


class BagContents(NamedTuple):
    path: str
    storage: str
    topics: Dict[str, str]            # topic -> msgtype
    qos: Dict[str, List[Qos]]         # topic -> offered QoS profiles (one per publisher)
    messages: List[BagMessage]        # in time order
    finished: bool                    # False: the recorder did not close it (killed); read up to its last flush
    metadata_count: int
    files: tuple = ()                 # the storage files read, in order
    version: int = 0                  # of metadata.yaml (0: a bare file without rosbag2 metadata)


def open_bag(path) -> BagContents:
    """All messages of a rosbag2 directory or a bare ``.mcap`` file, in time order; :class:`BagError` otherwise.

    Reading is bounded (:mod:`irldc_ros.bagcheck`): regular files only, size limits, capped chunk
    decompression, a time limit on sqlite3, metadata validated field by field.
    """
    path = Path(path)
    bare = path.suffix == ".mcap" and not path.is_dir()
    if not bare and not path.is_dir():
        raise BagError(path, "no such bag directory" if not os.path.lexists(path) else "not a rosbag2 directory")
    try:
        with bagcheck.decompression_budget():
            return _open_file(path) if bare else _open_dir(path)
    except bagcheck.Refused as exc:
        raise BagError(path, str(exc)) from None
    except (RecursionError, MemoryError) as exc:
        raise BagError(path, f"unreadable: {'nested too deeply' if isinstance(exc, RecursionError) else 'too large'}"
                       ) from None


def _listed(path, meta):
    """``({topic: type}, {topic: offers})`` of validated metadata."""
    listed, qos = {}, {}
    for entry in meta["topics_with_message_count"]:
        tm = entry["topic_metadata"]
        listed[tm["name"]] = tm["type"]
        try:
            qos[tm["name"]] = bag_qos.parse_offers(tm.get("offered_qos_profiles"))
        except bag_qos.QosError as exc:
            raise BagError(path, f"metadata.yaml: bad offered_qos_profiles for {tm['name']}: {exc}") from None
    return listed, qos


def _open_dir(path):
    meta = _read_metadata(path)
    storage = meta["storage_identifier"]
    files = [path / Path(name).name for name in meta["relative_file_paths"]]
    listed, qos = _listed(path, meta)
    expected = meta["message_count"]
    finished = (meta.get("custom_data") or {}).get("recording") != "in progress"
    topics, messages = {}, []
    for data_path in files:
        size = bagcheck.regular_file(data_path, f"storage file {data_path.name}").st_size
        if storage == "sqlite3":
            if os.path.lexists(f"{data_path}-journal"):
                # Killed mid-transaction: the committed part is what a rollback of the journal leaves.
                found, read = _read_sqlite_with_journal(path, data_path, size)
                finished = False
            else:
                found, read = _read_sqlite(path, data_path)
        else:
            found, read, closed, _ = _read_mcap(path, data_path, size)
            finished = finished and closed
        topics.update(found)
        messages.extend(read)
    if len(messages) < expected:
        raise BagError(path, f"truncated: metadata.yaml lists {expected} messages, the {storage} "
                             f"file{'s hold' if len(files) > 1 else ' holds'} {len(messages)} readable ones")
    for topic, msgtype in listed.items():
        topics.setdefault(topic, msgtype)
    messages.sort(key=lambda m: m.t_ns)
    return BagContents(str(path), storage, topics, qos, messages, finished, expected,
                       tuple(str(f) for f in files), meta["version"])


def _open_file(path):
    """A bare ``.mcap``: its topics and QoS from the ``rosbag2`` metadata record Jazzy embeds, else its channels."""
    size = bagcheck.regular_file(path, path.name).st_size
    topics, messages, closed, extra = _read_mcap(path, path, size)
    if not closed and not topics and extra["metadata"] is None:
        raise BagError(path, "no whole MCAP record after its magic: a recording killed at once, or not an MCAP file")
    qos, version = extra["qos"], 0
    if extra["metadata"] is not None:
        meta = bagcheck.parse_metadata(extra["metadata"].encode("utf8"), what=f"{path.name}'s rosbag2 metadata",
                                      embedded=True)
        listed, qos = _listed(path, meta)
        version = meta["version"]
        for topic, msgtype in listed.items():
            topics.setdefault(topic, msgtype)
    messages.sort(key=lambda m: m.t_ns)
    return BagContents(str(path), "mcap", topics, qos, messages, closed, 0, (str(path),), version)


def _read_metadata(path):
    """``metadata.yaml`` read (a regular file, bounded) and validated by :func:`bagcheck.validate_metadata`."""
    meta_path = path / "metadata.yaml"
    if not os.path.lexists(meta_path):
        raise BagError(path, "not a rosbag2 directory (no metadata.yaml)")
    meta = bagcheck.parse_metadata(bagcheck.read_metadata_bytes(meta_path))
    for name in meta["relative_file_paths"]:
        bagcheck.regular_file(path / Path(name).name, f"storage file {Path(name).name}")
    return meta


def _why(exc):
    """What a reader's exception says about the file: its message, or for a bare internal error (a KeyError
    naming a field, a struct error from a length that lies) that the file is likely corrupt."""
    text = str(exc)
    if type(exc) in (ValueError, McapError) or isinstance(exc, OSError) and text:
        return text
    return f"corrupt file? ({type(exc).__name__}{': ' + text if text else ''})"


def _end(f, size):
    """Whether the reader got to the end of the file."""
    return f.tell() >= size


class _Cut(Exception):
    """The last record of the file is not whole (``mcap``'s reader hands a short read on at the end of a file)."""


def _chunk_records(data_path, chunk: Chunk):
    """The records of a chunk, inflated within bounds, its CRC-32 checked (0: not computed)."""
    if not chunk.compression and len(chunk.data) != chunk.uncompressed_size:
        raise _Cut()
    if chunk.compression:
        inflate = bagcheck.DECOMPRESSORS.get(chunk.compression)
        if inflate is None:
            raise bagcheck.Refused(f"{data_path.name}: chunk compression {chunk.compression!r} is not supported")
        raw = inflate(chunk.data, chunk.uncompressed_size)
        if len(raw) != chunk.uncompressed_size:
            raise bagcheck.Refused(f"{data_path.name} is corrupt: a {chunk.compression} chunk inflates to "
                                   f"{len(raw)} bytes, not the {chunk.uncompressed_size} its header announces")
        chunk = Chunk(compression="", data=raw, message_end_time=chunk.message_end_time,
                      message_start_time=chunk.message_start_time, uncompressed_crc=chunk.uncompressed_crc,
                      uncompressed_size=len(raw))
    try:
        return breakup_chunk(chunk, validate_crc=True)
    except (EndOfFile, struct.error):
        raise ValueError(f"{data_path.name}: a chunk's records run past its end (corrupt file?)") from None


def _read_mcap(bag, data_path, size):
    """``(topics, messages, finished, {"qos": channel offers, "metadata": embedded metadata.yaml or None})``
    of one MCAP file read in file order; an unfinished file (no footer) up to its last whole record."""
    schemas, channels, messages, qos = {}, {}, [], {}
    extra = {"metadata": None, "qos": qos}
    closed = in_summary = False

    def handle(record):
        if isinstance(record, Schema):
            schemas[record.id] = record.name
        elif isinstance(record, Channel):
            msgtype = schemas.get(record.schema_id, "")
            if not bagcheck.MSGTYPE.match(msgtype):
                raise bagcheck.Refused(f"{data_path.name}: channel {bagcheck.shown(record.topic)} has type "
                                       f"{bagcheck.shown(msgtype)}, not pkg/msg/Type")
            channels[record.id] = (record.topic, msgtype)
            text = record.metadata.get("offered_qos_profiles", "")
            try:
                qos.setdefault(record.topic, bag_qos.parse_offers(text))
            except bag_qos.QosError:
                qos.setdefault(record.topic, [])      # metadata.yaml's (a bag directory) or none (a bare file)
        elif isinstance(record, Message):
            if record.channel_id in channels:
                messages.append(BagMessage(*channels[record.channel_id], record.log_time, record.data))

    f = open(data_path, "rb")
    try:
        for record in StreamReader(f, emit_chunks=True, record_size_limit=size).records:
            if isinstance(record, Chunk):
                try:
                    inner = _chunk_records(data_path, record)
                except (_Cut, bagcheck.Refused, ValueError):
                    if not _end(f, size) or closed or (record.compression == "" and len(record.data)
                                                     == record.uncompressed_size):
                        raise
                    raise _Cut() from None          # a compressed chunk the kill cut short
                for r in inner:
                    handle(r)
            elif isinstance(record, DataEnd):
                in_summary = True           # what follows repeats the data section's schemas and channels
            elif isinstance(record, Footer):
                closed = True
            elif isinstance(record, Metadata):
                if record.name == "rosbag2":
                    extra["metadata"] = record.metadata.get("serialized_metadata")
            elif not in_summary:
                handle(record)
    except (EndOfFile, RecordLengthLimitExceeded, _Cut, struct.error) as exc:
        if isinstance(exc, struct.error) and not (_end(f, size) and not closed):
            raise BagError(bag, f"unreadable mcap storage: {_why(exc)}") from None
        if closed:
            raise BagError(bag, f"unreadable mcap storage: {data_path.name} ends after its footer") from None
        # No footer: its recorder never closed it. What was read is its complete records.
    except InvalidMagic:
        raise BagError(bag, f"{data_path.name} is not an MCAP file") from None
    except CRCValidationError as exc:
        raise BagError(bag, f"{data_path.name} is corrupt: the chunk of messages from t={exc.record.message_start_time}"
                            " ns fails its CRC-32 (damaged on disk?)") from None
    except bagcheck.Refused:
        raise
    except (McapError, OSError, ValueError, KeyError, IndexError, struct.error, UnicodeDecodeError) as exc:
        raise BagError(bag, f"unreadable mcap storage: {_why(exc)}") from None
    finally:
        f.close()
    return {t: m for t, m in channels.values()}, messages, closed, extra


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
