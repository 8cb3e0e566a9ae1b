"""Shared fixtures. Tests import the packages from the colcon install (symlinked to src/)."""

import faulthandler
import os
import signal
import sys
import warnings
from pathlib import Path

import pytest

from domain_processes import processes_on_domain

ROOT = Path(__file__).resolve().parents[1]
for pkg in ("irldc_core", "irldc_ros_base", "irldc_ros", "epuck_sim"):
    path = ROOT / "src" / pkg
    if path.is_dir() and str(path) not in sys.path:
        sys.path.append(str(path))

# Started in the background by a non-interactive shell (`.ci/run &`, nohup), this process inherits
# SIGINT ignored, and so would every program a test starts: each Ctrl-C test would then test nothing
# (or hang). A handler here makes the children start with the default disposition again.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)


BACKSTOP_AFTER = float(os.environ.get("IRLDC_TEST_BACKSTOP", "60"))
_backstop_stderr = []        # a copy of the real stderr, taken while pytest's capture is suspended


def pytest_configure(config):
    _backstop_stderr.append(os.dup(sys.stderr.fileno()))


def _timeout_of(item):
    """The test's pytest-timeout limit as that plugin takes it: its marker, else --timeout, else
    pytest.ini; 0 (no backstop) when the plugin is not loaded."""
    marker = item.get_closest_marker("timeout")
    if marker and marker.args:
        return float(marker.args[0])
    try:
        option = item.config.getoption("timeout")
        return float(option if option is not None else item.config.getini("timeout") or 0)
    except (ValueError, TypeError):
        return 0.0


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):
    """A backstop to pytest-timeout (pytest.ini): its SIGALRM is handled only when Python
    runs again, so a test stuck inside C code (a DDS participant teardown) would hang the
    run. The faulthandler's own thread dumps every thread's stack and exits instead."""
    limit = _timeout_of(item)
    if limit > 0:
        faulthandler.dump_traceback_later(limit + BACKSTOP_AFTER, exit=True, file=_backstop_stderr[0])
    try:
        yield
    finally:
        if limit > 0:
            faulthandler.cancel_dump_traceback_later()


# The files that took longest (summed test seconds, a loaded run's junit XML, 21 Dec), started first: with
# `./project test` (pytest-xdist --dist loadfile --no-loadscope-reorder) a long file that starts last holds the
# run's end while the other workers stand idle. The other files keep their collection order after these.
LONGEST_FIRST = (
    "experiments/test_executors_and_cli.py", "ros/test_estimator_link.py", "rosbag/test_rosbag_dds.py",
    "epuck/test_end_to_end.py", "experiments/test_studies.py", "ros/test_active_learner.py",
    "ros/test_log_failures.py", "ros/test_session.py", "core/test_active.py", "epuck/test_session_real_robot.py",
    "ros/test_durability.py", "rosbag/test_rosbag_replay.py", "ros/test_session_out.py", "ros/test_bad_input.py")


def pytest_collection_modifyitems(config, items):
    rank = {name: i for i, name in enumerate(LONGEST_FIRST)}
    here = Path(__file__).resolve().parent

    def key(item):
        try:
            return rank.get(item.path.resolve().relative_to(here).as_posix(), len(rank))
        except ValueError:
            return len(rank)
    items.sort(key=key)         # stable: within a rank, collection order


@pytest.fixture
def ros_domain(monkeypatch):
    """Isolated DDS for one test: a fresh ROS_DOMAIN_ID and localhost-only discovery.

    Sets the variables in this process (for rclpy.init here) and so in every child
    process the test starts. Yields the domain id.
    """
    from irldc_ros.domain_ids import claim_domain_id

    domain, handle = claim_domain_id()
    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain))
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    monkeypatch.delenv("ROS_LOCALHOST_ONLY", raising=False)
    try:
        yield domain
    finally:
        # A process a test failed to stop must not publish into the next test that claims this id.
        left = processes_on_domain(domain, under=ROOT)
        for pid, _ in left:
            try:
                os.kill(pid, signal.SIGKILL)
            except OSError:
                pass
        if left:
            warnings.warn(f"killed {len(left)} process(es) left running on ROS_DOMAIN_ID={domain}")
        handle.close()


# The node-graph fixtures of test/ros/graph_helpers.py, for every folder that starts nodes over DDS
# (test/ros, test/highway_ros, test/web); imported when a test asks for them.
sys.path.insert(0, str(Path(__file__).resolve().parent / "ros"))


@pytest.fixture
def nodes(ros_domain, tmp_path):
    from graph_helpers import Nodes
    n = Nodes(tmp_path)
    yield n
    n.stop_all()


@pytest.fixture
def probe(ros_domain):
    from graph_helpers import Probe
    p = Probe()
    yield p
    p.close()
