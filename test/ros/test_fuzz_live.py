"""A short run of the live fuzzing (benchmarks/fuzz_live.py; the long run there): a few hundred hostile
messages on every subscribed topic of running nodes over real DDS, and hostile websocket and HTTP input to
teach_web — no node dies, every node answers after, no node log holds a traceback."""

import importlib.util
import io
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
pytestmark = [pytest.mark.ros]


def load_fuzzer():
    spec = importlib.util.spec_from_file_location("fuzz_live", ROOT / "benchmarks" / "fuzz_live.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module          # its dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


@pytest.mark.timeout(120)
def test_a_few_hundred_hostile_messages_and_requests_leave_every_node_running_and_answering(ros_domain):
    fuzz = load_fuzzer()
    out = io.StringIO()
    tally = fuzz.fuzz(200, 100, seed=29, hang=20.0, out=out)
    assert tally.dds == 200 and tally.web == 100 and tally.checks >= 1, out.getvalue()
    assert tally.ok, out.getvalue()
