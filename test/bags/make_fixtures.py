"""Derive the small and the broken fixture bags from the recorded ``grid_good`` session.

    python test/bags/make_fixtures.py            # rewrites every derived bag below
    python test/bags/make_fixtures.py --out DIR  # writes them into DIR instead (test_documented_commands)

Each holds the topics that have messages in it and is written with
:class:`irldc_ros.bagio.SessionBagWriter`, the writer the recorder uses, from
the messages of ``grid_good`` as recorded — bytes unchanged except where a
fixture's point is to change them. ``truncated`` is flushed after every
experience record, as the recorder does (many small chunks, so a cut leaves
some readable); the others are one chunk (smaller):

- ``grid_short``: the session up to its 40th experience record (all of them
  demonstrations, ``source 0``) with every topic recorded until then: a quick fixture.
- ``grid_short_sqlite3``: the same messages in sqlite3 storage.
- ``grid_short_extra_topics``: ``grid_short`` plus topics outside the
  contract (``/chatter``, ``/robot_description``), which tools must ignore.
- ``truncated``: ``grid_short`` with its MCAP file cut at 60 % of its data
  section, mid-chunk (``metadata.yaml`` still lists every message).
- ``wrong_type``: ``irldc/experience`` recorded as ``std_msgs/msg/Float64MultiArray``.
- ``no_experience``: a recording with every topic and no experience record.
- ``state_out_of_range``: record 25 has state 100 (a 10×10 grid has 0..99).
- ``unknown_source``: record 25 has source 7 (the contract knows 0 and 1).
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
sys.path.insert(0, str(ROOT / "src" / "irldc_ros"))

from irldc_ros import bagio  # noqa: E402

SHORT_RECORDS = 40
BROKEN_RECORD = 25          # 1-based index of the record the contract-breaking fixtures change
EXPERIENCE = "/irldc/experience"


def write(path, contents, messages, *, storage="mcap", types=None, flush_each=False):
    """A bag at ``path`` holding ``messages`` (BagMessage): the topics that have messages (and
    ``irldc/experience``), typed as in ``contents`` unless ``types`` says otherwise."""
    path = Path(path)
    if path.exists():
        shutil.rmtree(path)
    used = {m.topic for m in messages} | {EXPERIENCE}
    types = {t: v for t, v in dict(contents.topics, **(types or {})).items() if t in used}
    with bagio.SessionBagWriter(path, storage, custom_data={"derived_by": "test/bags/make_fixtures.py"}) as bag:
        for topic, msgtype in types.items():
            qos = contents.qos.get(topic) or [bagio.bag_qos(10)]
            bag.add_topic(topic, msgtype, qos[0])
        for msg in messages:
            bag.write(msg.topic, msg.t_ns, msg.raw)
            if flush_each and msg.topic == EXPERIENCE:
                bag.flush(sync=False)
    return path


def short_messages(contents):
    """Messages up to and including the SHORT_RECORDS-th experience record."""
    out, seen = [], 0
    for msg in contents.messages:
        out.append(msg)
        if msg.topic == EXPERIENCE:
            seen += 1
            if seen == SHORT_RECORDS:
                break
    return out


def rewrite_experience(store, messages, index, field, value):
    """``messages`` with field ``field`` of the ``index``-th (1-based) experience record set to ``value``."""
    out, seen = [], 0
    for msg in messages:
        if msg.topic == EXPERIENCE:
            seen += 1
            if seen == index:
                data = store.deserialize_cdr(msg.raw, msg.msgtype)
                data.data = data.data.copy()
                data.data[field] = value
                msg = msg._replace(raw=bytes(store.serialize_cdr(data, msg.msgtype)))
        out.append(msg)
    return out


def as_float_arrays(store, messages):
    """Experience records re-typed as Float64MultiArray (same layout, same values)."""
    out = []
    cls = store.types["std_msgs/msg/Float64MultiArray"]
    for msg in messages:
        if msg.topic == EXPERIENCE:
            data = store.deserialize_cdr(msg.raw, msg.msgtype)
            f = cls(layout=data.layout, data=data.data.astype(np.float64))
            msg = bagio.BagMessage(msg.topic, "std_msgs/msg/Float64MultiArray", msg.t_ns,
                                   bytes(store.serialize_cdr(f, "std_msgs/msg/Float64MultiArray")))
        out.append(msg)
    return out


def extra_topic_messages(store, messages):
    """``messages`` plus a chatter every tenth message and one robot description."""
    string = store.types["std_msgs/msg/String"]
    out = []
    for i, msg in enumerate(messages):
        out.append(msg)
        if i % 10 == 0:
            out.append(bagio.BagMessage("/chatter", "std_msgs/msg/String", msg.t_ns + 1,
                                        bytes(store.serialize_cdr(string(data=f"hello {i}"), "std_msgs/msg/String"))))
    description = store.serialize_cdr(string(data="<robot name='epuck'/>"), "std_msgs/msg/String")
    out.insert(1, bagio.BagMessage("/robot_description", "std_msgs/msg/String", messages[0].t_ns + 2, bytes(description)))
    return out


def parser():
    p = argparse.ArgumentParser(prog="make_fixtures.py", description=__doc__.split("\n\n")[0])
    p.add_argument("--out", type=Path, default=HERE,
                   help="folder for the derived bags (default: test/bags, beside grid_good)")
    return p


def main(argv=None):
    out_dir = parser().parse_args(argv).out
    good = bagio.open_bag(HERE / "grid_good")
    store = bagio.typestore()
    short = short_messages(good)
    made = [write(out_dir / "grid_short", good, short),
            write(out_dir / "grid_short_sqlite3", good, short, storage="sqlite3")]
    extra = extra_topic_messages(store, short)
    made.append(write(out_dir / "grid_short_extra_topics", good, extra,
                      types={"/chatter": "std_msgs/msg/String", "/robot_description": "std_msgs/msg/String"}))

    truncated = write(out_dir / "truncated", good, short, flush_each=True)
    mcap = truncated / "truncated.mcap"
    data = mcap.read_bytes()
    summary_start = int.from_bytes(data[-37 + 9:-37 + 17], "little")     # from the MCAP footer
    mcap.write_bytes(data[: int(summary_start * 0.6)])
    made.append(truncated)

    made.append(write(out_dir / "wrong_type", good, as_float_arrays(store, short),
                      types={EXPERIENCE: "std_msgs/msg/Float64MultiArray"}))
    made.append(write(out_dir / "no_experience", good, [m for m in short if m.topic != EXPERIENCE]))
    made.append(write(out_dir / "state_out_of_range", good, rewrite_experience(store, short, BROKEN_RECORD, 1, 100)))
    made.append(write(out_dir / "unknown_source", good, rewrite_experience(store, short, BROKEN_RECORD, 5, 7)))
    for path in made:
        size = sum(f.stat().st_size for f in path.iterdir())
        shown = path.relative_to(ROOT) if path.is_relative_to(ROOT) else path
        print(f"{shown}: {size / 1024:.1f} kB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
