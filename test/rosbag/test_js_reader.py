"""The project's bags in Foxglove's JavaScript readers (issue 31): ``@mcap/core`` reads every record and
``@foxglove/rosmsg2-serialization`` decodes every message, as Foxglove Studio would, with the counts the
project's own reader gives. The readers are pinned in test/js/package.json (``./project setup`` installs
them with ``npm ci`` where npm is; without it this test skips with one line)."""

import collections
import json
import shutil
import subprocess
from pathlib import Path

import pytest

from irldc_ros.bagio import open_bag

JS = Path(__file__).resolve().parents[1] / "js"
BAGS = Path(__file__).resolve().parents[1] / "bags"
OWN = sorted(p for p in BAGS.glob("*/*.mcap"))          # the project's fixtures (rosbag2's own are in rosbag2/)
WHOLE = [p for p in OWN if p.parent.name != "truncated"]   # truncated/: a file cut short under a finished metadata


def js_read(path):
    proc = subprocess.run(["node", str(JS / "read_bag.mjs"), str(path)], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)


@pytest.fixture(scope="module")
def node():
    if shutil.which("node") is None or not (JS / "node_modules" / "@mcap" / "core").is_dir():
        pytest.skip("Foxglove's JavaScript readers are not installed (needs node and npm: ./project setup)")


def test_there_are_bags_of_our_writer_to_read():
    assert len(OWN) >= 8


@pytest.mark.parametrize("path", WHOLE, ids=lambda p: p.parent.name)
def test_every_message_of_our_bags_decodes_in_foxgloves_javascript_readers(node, path):
    got = js_read(path)
    assert got["failures"] == [] and got["decoded"] == got["messages"] > 0
    bag = open_bag(path.parent)
    ours = collections.Counter("/" + m.topic.lstrip("/") for m in bag.messages)
    if bag.finished:
        assert got["topics"] == dict(ours)
    else:           # killed mid-recording: ours reads to its last whole chunk, the stream reader record by record
        assert all(n <= got["topics"].get(topic, 0) for topic, n in ours.items())


def test_a_bag_cut_short_reads_there_as_far_as_our_reader_says_it_can(node):
    """Our reader refuses it, saying how many messages are readable; Foxglove's decodes exactly those."""
    import re
    from irldc_ros.bagio import BagError
    with pytest.raises(BagError) as refused:
        open_bag(BAGS / "truncated")
    readable = int(re.search(r"holds (\d+) readable", str(refused.value)).group(1))
    got = js_read(BAGS / "truncated" / "truncated.mcap")
    assert got["failures"] == [] and got["decoded"] == got["messages"] == readable


def test_a_corrupted_message_is_a_decode_failure_there(node, tmp_path):
    """The check can fail: a chunk's bytes flipped is refused by the JavaScript reader (its CRC)."""
    data = bytearray((BAGS / "grid_short" / "grid_short.mcap").read_bytes())
    data[len(data) // 2] ^= 0xFF
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    proc = subprocess.run(["node", str(JS / "read_bag.mjs"), str(bad)], capture_output=True, text=True, timeout=60)
    assert proc.returncode != 0 or json.loads(proc.stdout)["failures"]
