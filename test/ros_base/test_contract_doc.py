"""docs/CONTRACT.md's topic table is the topic table of the code (irldc_ros_base.topics).

Every topic the code declares has its row, with its message type, its QoS and whether the recorder
records it by default (``topics.ALL``); every row is a topic of the code. A topic added, retyped or
given another QoS in ``topics.py`` without its row, or the other way round, fails here.
"""

import re
from pathlib import Path

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from irldc_ros_base import topics

CONTRACT = Path(__file__).resolve().parents[2] / "docs" / "CONTRACT.md"
ROW = re.compile(r"^\| `([^`]+)` \| ([\w/]+)[^|]* \| [^|]+ \| ([^|]+) \| (yes|no) \|$", re.M)


def qos_words(qos):
    """How the table says a QoS: ``reliable, transient local, 1``, ``reliable, keep all``, ``sensor data``."""
    if qos is topics.SENSOR:
        return "sensor data"
    if isinstance(qos, int):
        return "default"
    assert isinstance(qos, QoSProfile), qos
    words = ["reliable" if qos.reliability == ReliabilityPolicy.RELIABLE else "best effort"]
    if qos.history == HistoryPolicy.KEEP_ALL:
        return ", ".join(words + ["keep all"])
    if qos.durability == DurabilityPolicy.TRANSIENT_LOCAL:
        words.append("transient local")
    elif qos.depth != 10:
        words.append("volatile")
    return ", ".join(words + [str(qos.depth)])


def code_table():
    declared = [t for t in vars(topics).values() if isinstance(t, topics.Topic)]
    return {t.name: (topics.msgtype_of(t.type).replace("/msg/", "/"), qos_words(t.qos), "yes" if t in topics.ALL else "no")
            for t in declared}


def doc_table():
    section = CONTRACT.read_text("utf8").split("\n## Topics\n", 1)[1].split("\n## ", 1)[0]
    return {name: (msgtype, qos.strip(), recorded) for name, msgtype, qos, recorded in ROW.findall(section)}


def test_the_qos_words_are_the_tables():
    assert qos_words(topics.LATCHED) == "reliable, transient local, 1"
    assert qos_words(topics.KEEP_ALL) == "reliable, keep all"
    assert qos_words(topics.RELIABLE_10) == "reliable, 10"
    assert qos_words(topics.LEARNER_EVENTS.qos) == "reliable, volatile, 100"
    assert qos_words(topics.SENSOR) == "sensor data"


def test_every_topic_of_the_code_has_its_row_and_every_row_a_topic():
    code, doc = code_table(), doc_table()
    assert len(code) >= 20
    missing = sorted(set(code) - set(doc))
    extra = sorted(set(doc) - set(code))
    assert not missing, f"docs/CONTRACT.md, 'Topics': no row for {', '.join(missing)}"
    assert not extra, f"docs/CONTRACT.md, 'Topics': rows for topics the code does not declare: {', '.join(extra)}"
    wrong = [f"{name}: the table says {doc[name]}, the code {code[name]}" for name in code if doc[name] != code[name]]
    assert not wrong, "docs/CONTRACT.md, 'Topics' (type, QoS, recorded):\n" + "\n".join(wrong)
