"""The checks :func:`irldc_ros.bagio.open_bag` runs on a rosbag2 directory before and while reading it.

A bag may come from anywhere; reading one is bounded in every way:

- **files**: only regular files are opened (a FIFO, a device such as ``/dev/zero`` or a
  directory in a file's place is refused at once), ``metadata.yaml`` is at most
  :data:`MAX_METADATA_BYTES`, the storage file at most :data:`MAX_STORAGE_BYTES` (also
  the bound of the copy a sqlite3 journal is rolled back on, which must fit the free
  space of the temporary directory);
- **metadata**: :func:`validate_metadata` is the one validator of ``metadata.yaml``: types
  and ranges of every field the reader uses;
- **MCAP chunks**: a chunk whose header announces more than :data:`MAX_CHUNK_BYTES`
  uncompressed is refused unread, and decompression stops one byte past the announced
  size (a chunk that lies about it is refused, not inflated); one bag inflates at most
  :data:`MAX_DECOMPRESSED_BYTES` in all (:data:`DECOMPRESSORS`, the MCAP reader's);
- **sqlite3**: :func:`read_sqlite` reads the ``topics`` and ``messages`` tables itself,
  only if they (and ``schema``, ``metadata``, ``message_definitions``) are plain tables —
  no view (a recursive CTE never ends), virtual table or generated column — and gives up
  after :data:`SQLITE_SECONDS` (a progress handler);
- **message types** (:func:`message_class`): only the types of the installed ROS interface
  packages are ever loaded, looked up in the Jazzy type definitions, never imported by a
  name taken from the bag.

Every refusal is a :class:`Refused` (a ValueError) whose text is the problem; bagio turns
it into ``<bag>: <problem>``.
"""

from __future__ import annotations

import contextlib
import importlib
import importlib.util
import os
import re
import shutil
import sqlite3
import stat
import threading
import time
from functools import lru_cache
from pathlib import Path
from urllib.parse import quote

from irldc_core.limits import shown as _shown

shown = _shown

MAX_METADATA_BYTES = 16 << 20
MAX_STORAGE_BYTES = 4 << 30
MAX_CHUNK_BYTES = 256 << 20
MAX_DECOMPRESSED_BYTES = 4 << 30
SQLITE_SECONDS = 60.0
MAX_TOPICS = 10_000
MAX_TEXT = 4096
METADATA_VERSION = 9
STORAGES = ("mcap", "sqlite3")
# pkg/msg/Type; pkg/Type (bags before Foxy); srv and action types (service events, action topics)
MSGTYPE = re.compile(r"[A-Za-z][A-Za-z0-9_]*/((msg|srv|action)/)?[A-Za-z][A-Za-z0-9_]*\Z")
MAX_FILES = 10_000
INT64_MAX = 2 ** 63 - 1
ROSBAG2_TABLES = ("topics", "messages", "schema", "metadata", "message_definitions")


class Refused(ValueError):
    """A bag (or a part of it) that is not read; ``str()`` is the problem."""


# ------------------------------------------------------------------ files
def regular_file(path: Path, what=None, limit=MAX_STORAGE_BYTES) -> os.stat_result:
    """``os.stat`` of a regular file of at most ``limit`` bytes; :class:`Refused` otherwise (nothing opened)."""
    what = what or path.name
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise Refused(f"{what} is missing") from None
    except OSError as exc:
        raise Refused(f"cannot read {what}: {exc.strerror or exc}") from None
    if not stat.S_ISREG(st.st_mode):
        raise Refused(f"{what} is not a regular file")
    if st.st_size > limit:
        raise Refused(f"{what} is {st.st_size} bytes, more than the {limit} this reader takes")
    return st


def read_metadata_bytes(path: Path) -> bytes:
    from irldc_core.limits import read_regular_file
    try:
        return read_regular_file(path, MAX_METADATA_BYTES)
    except OSError as exc:
        raise Refused(f"cannot read metadata.yaml: {exc.strerror or exc}") from None
    except ValueError as exc:
        raise Refused(f"metadata.yaml: {exc}") from None


def bounded_copy(src: Path, dst: Path, size_limit: int):
    """Copy at most ``size_limit`` bytes (the size :func:`regular_file` saw) of a regular file; Refused if more."""
    copied = 0
    with open(src, "rb", buffering=0) as fin, open(dst, "wb") as fout:
        while True:
            block = fin.read(min(1 << 20, size_limit + 1 - copied))
            if not block:
                break
            copied += len(block)
            if copied > size_limit:
                raise Refused(f"{src.name} grew past {size_limit} bytes while it was copied")
            fout.write(block)


def check_room(directory, needed: int):
    free = shutil.disk_usage(directory).free
    if needed > free:
        raise Refused(f"rolling the journal back needs a {needed}-byte copy; {directory} has {free} bytes free")


# ------------------------------------------------------------------ metadata
def _int(value, lo=0, hi=INT64_MAX):
    return type(value) is int and lo <= value <= hi


def _text(value, allow_empty=False):
    return isinstance(value, str) and (allow_empty or value) and len(value) <= MAX_TEXT


def validate_metadata(doc, what="metadata.yaml") -> dict:
    """The ``rosbag2_bagfile_information`` mapping of a parsed ``metadata.yaml``, every field the reader uses
    checked for type and range; :class:`Refused` naming the field otherwise."""
    if not isinstance(doc, dict) or not isinstance(doc.get("rosbag2_bagfile_information"), dict):
        raise Refused(f"{what} is not rosbag2 metadata (no rosbag2_bagfile_information mapping)")
    meta = doc["rosbag2_bagfile_information"]

    def bad(field, problem):
        return Refused(f"{what}: {field}: {problem}")

    version = meta.get("version")
    if not _int(version, 1, INT64_MAX):
        raise bad("version", f"expected a positive integer, got {_shown(version)}")
    if version > METADATA_VERSION:
        raise Refused(f"metadata version {version} is newer than this reader knows ({METADATA_VERSION})")
    storage = meta.get("storage_identifier")
    if not isinstance(storage, str) or storage not in STORAGES:
        raise Refused(f"storage {_shown(storage)} is not supported ({', '.join(STORAGES)})")
    files = meta.get("relative_file_paths")
    if not isinstance(files, list) or not all(_text(f) for f in files) or len(files) > MAX_FILES:
        raise bad("relative_file_paths", f"expected a list of at most {MAX_FILES} file names")
    if not files:
        raise Refused("metadata.yaml lists no storage file")
    if len(set(files)) != len(files):
        raise bad("relative_file_paths", "a file is listed twice")
    if not _int(meta.get("message_count")):
        raise bad("message_count", f"expected an integer ≥ 0, got {_shown(meta.get('message_count'))}")
    for key, inner in (("duration", "nanoseconds"), ("starting_time", "nanoseconds_since_epoch")):
        value = meta.get(key)
        if not isinstance(value, dict) or not _int(value.get(inner), -INT64_MAX - 1):
            raise bad(key, f"expected {{{inner}: integer}}, got {_shown(value)}")
    topics = meta.get("topics_with_message_count")
    if not isinstance(topics, list) or len(topics) > MAX_TOPICS:
        raise bad("topics_with_message_count", f"expected a list of at most {MAX_TOPICS} topics")
    seen = set()
    for i, entry in enumerate(topics):
        tm = entry.get("topic_metadata") if isinstance(entry, dict) else None
        if not isinstance(tm, dict):
            raise bad(f"topics_with_message_count[{i}]", "expected {topic_metadata: {...}, message_count: n}")
        name, msgtype = tm.get("name"), tm.get("type")
        if not _text(name):
            raise bad(f"topics_with_message_count[{i}].name", f"expected a topic name, got {_shown(name)}")
        if name in seen:
            raise bad(f"topics_with_message_count[{i}].name", f"{_shown(name)} is listed twice")
        seen.add(name)
        if not isinstance(msgtype, str) or not MSGTYPE.match(msgtype):
            raise bad(f"topics_with_message_count[{i}].type", f"expected pkg/msg/Type, got {_shown(msgtype)}")
        if not _text(tm.get("serialization_format")):
            raise bad(f"topics_with_message_count[{i}].serialization_format",
                      f"expected a string, got {_shown(tm.get('serialization_format'))}")
        qos = tm.get("offered_qos_profiles", [])
        if not isinstance(qos, (list, str)) or (isinstance(qos, list) and not all(isinstance(q, dict) for q in qos)):
            raise bad(f"topics_with_message_count[{i}].offered_qos_profiles", "expected a list of QoS mappings")
        digest = tm.get("type_description_hash", "")
        if not _text(digest, allow_empty=True):
            raise bad(f"topics_with_message_count[{i}].type_description_hash", "expected a string")
        if not _int(entry.get("message_count", 0)):
            raise bad(f"topics_with_message_count[{i}].message_count",
                      f"expected an integer ≥ 0, got {_shown(entry.get('message_count'))}")
    for key in ("compression_format", "compression_mode", "ros_distro"):
        value = meta.get(key)
        if value is not None and not _text(value, allow_empty=True):
            raise bad(key, f"expected a string, got {_shown(value)}")
    if (meta.get("compression_mode") or "").lower() not in ("", "none"):
        raise Refused("compressed bags are not supported; decompress with `ros2 bag convert`")
    custom = meta.get("custom_data")
    if custom is not None and not (isinstance(custom, dict) and len(custom) <= MAX_TOPICS
                                   and all(isinstance(k, str) and isinstance(v, str) for k, v in custom.items())):
        raise bad("custom_data", f"expected a mapping of strings to strings, got {_shown(custom)}")
    listed = meta.get("files")
    if listed is not None and not (isinstance(listed, list) and all(isinstance(f, dict) for f in listed)):
        raise bad("files", "expected a list of mappings")
    return meta


def parse_metadata(raw: bytes, what="metadata.yaml", embedded=False) -> dict:
    """``metadata.yaml``'s bytes parsed (safe YAML) and validated; ``embedded``: the copy rosbag2 keeps in an
    MCAP's ``rosbag2`` metadata record (the inner mapping, without ``rosbag2_bagfile_information``)."""
    import yaml
    loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
    try:
        doc = yaml.load(raw, Loader=loader)
    except RecursionError:
        raise Refused(f"{what} is not valid YAML (nested too deeply)") from None
    except yaml.YAMLError:
        raise Refused(f"{what} is not valid YAML") from None
    except (ValueError, TypeError, OverflowError) as exc:
        raise Refused(f"{what} is not valid YAML ({exc})") from None
    return validate_metadata({"rosbag2_bagfile_information": doc} if embedded else doc, what)


# ------------------------------------------------------------------ MCAP chunk decompression
_budget = threading.local()


@contextlib.contextmanager
def decompression_budget(limit=MAX_DECOMPRESSED_BYTES):
    """Within the block, the chunks decompressed in this thread add up to at most ``limit`` bytes."""
    _budget.left = limit
    try:
        yield
    finally:
        del _budget.left


def _spend(n):
    left = getattr(_budget, "left", None)
    if left is not None:
        if n > left:
            raise Refused(f"its chunks inflate to more than {MAX_DECOMPRESSED_BYTES} bytes in all")
        _budget.left = left - n


def _bounded(new_decompressor, name):
    def decompress(data, size):
        if not 0 <= size <= MAX_CHUNK_BYTES:
            raise Refused(f"an MCAP chunk announces {size} bytes uncompressed, more than the {MAX_CHUNK_BYTES} "
                          "this reader inflates")
        _spend(size)
        try:
            raw = new_decompressor().decompress(data, max_length=size + 1)
        except Exception as exc:           # the codecs' own error types for a corrupt stream
            raise Refused(f"corrupt {name} chunk: {exc}") from None
        if len(raw) > size:
            raise Refused(f"an MCAP {name} chunk inflates beyond the {size} bytes its header announces")
        return raw
    return decompress


def _decompressors():
    try:
        from compression import zstd
    except ImportError:
        from backports import zstd
    import lz4.frame
    return {"zstd": _bounded(zstd.ZstdDecompressor, "zstd"), "lz4": _bounded(lz4.frame.LZ4FrameDecompressor, "lz4")}


# The MCAP reader's chunk decompressors: bounded and streaming (irldc_ros.bag_read).
DECOMPRESSORS = _decompressors()


# ------------------------------------------------------------------ sqlite3
def _connect(path: Path, *, read_only: bool, seconds: float):
    """A connection whose queries are stopped (``sqlite3.OperationalError``) once ``seconds`` have passed."""
    uri = f"file:{quote(str(path))}?mode={'ro' if read_only else 'rw'}"
    conn = sqlite3.connect(uri, uri=True)
    deadline = time.monotonic() + seconds
    conn.set_progress_handler(lambda: time.monotonic() > deadline, 10_000)
    return conn


def read_sqlite(path: Path, *, read_only=True, seconds=None):
    """``({topic_id: (name, type)}, [(topic_id, timestamp, data)] in time order)`` of a rosbag2 sqlite3 file.

    Read with this process's sqlite3, within ``seconds`` (default :data:`SQLITE_SECONDS`); only plain tables
    are read (see the module docstring). :class:`Refused` or ``sqlite3.Error`` otherwise.
    """
    seconds = SQLITE_SECONDS if seconds is None else seconds
    deadline = time.monotonic() + seconds
    conn = _connect(path, read_only=read_only, seconds=seconds)
    try:
        objects = conn.execute("SELECT type, name, sql FROM sqlite_master").fetchall()
        for kind, name, sql in objects:
            if name in ROSBAG2_TABLES and (kind != "table" or not isinstance(sql, str)
                                           or not sql.lstrip().upper().startswith("CREATE TABLE")):
                raise Refused(f"{path.name}: {name} is a {kind if kind != 'table' else 'virtual table'}, "
                              "not a plain table")
        tables = {name for kind, name, _ in objects if kind == "table"}
        for table, columns in (("topics", ("id", "name", "type")), ("messages", ("topic_id", "timestamp", "data"))):
            if table not in tables:
                raise Refused(f"{path.name}: no {table} table")
            info = conn.execute(f"PRAGMA table_xinfo({table})").fetchall()
            if any(row[6] for row in info):
                raise Refused(f"{path.name}: {table} has generated columns")
            missing = set(columns) - {row[1] for row in info}
            if missing:
                raise Refused(f"{path.name}: {table} has no column {', '.join(sorted(missing))}")
        topics = {}
        for tid, name, msgtype in conn.execute("SELECT id, name, type FROM topics"):
            if type(tid) is not int or not _text(name) or not _text(msgtype):
                raise Refused(f"{path.name}: a topics row is not (integer id, name, type)")
            topics[tid] = (name, msgtype)
            if len(topics) > MAX_TOPICS:
                raise Refused(f"{path.name}: more than {MAX_TOPICS} topics")
        rows = []
        for row in conn.execute("SELECT topic_id, timestamp, data FROM messages ORDER BY timestamp"):
            tid, t_ns, data = row
            if type(tid) is not int or type(t_ns) is not int or type(data) is not bytes:
                raise Refused(f"{path.name}: a messages row is not (integer topic_id, integer timestamp, blob data)")
            rows.append(row)
        return topics, rows
    except sqlite3.OperationalError:
        if time.monotonic() > deadline:         # the connection's progress handler stopped the query
            raise Refused(f"{path.name}: reading took more than {seconds:g} s") from None
        raise
    finally:
        conn.close()


# ------------------------------------------------------------------ message types
@lru_cache(maxsize=1)
def installed_message_types():
    """``{"pkg/msg/Type": (pkg, Type)}`` of the Jazzy interface types whose package is installed here.

    The names come from the Jazzy type definitions (rosbags' typestore), never from a bag; a package
    counts as installed when Python can find it (found, not imported).
    """
    from rosbags.typesys import Stores, get_typestore
    installed, types = {}, {}
    for msgtype in get_typestore(Stores.ROS2_JAZZY).fielddefs:
        pkg, kind, name = msgtype.split("/")
        if kind != "msg":
            continue
        if pkg not in installed:
            installed[pkg] = importlib.util.find_spec(pkg) is not None
        if installed[pkg]:
            types[msgtype] = (pkg, name)
    return types


def message_class(msgtype: str):
    """The rclpy message class of ``pkg/msg/Type``, if it is an installed interface type; else Refused."""
    entry = installed_message_types().get(msgtype) if isinstance(msgtype, str) else None
    if entry is None:
        raise Refused(f"message type {_shown(msgtype)} is not a type of the installed ROS interface packages")
    pkg, name = entry
    cls = getattr(importlib.import_module(f"{pkg}.msg"), name, None)
    if cls is None or not hasattr(type(cls), "__import_type_support__"):     # a rosidl-generated message
        raise Refused(f"message type {msgtype} is not installed here")
    return cls
