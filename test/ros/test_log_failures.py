"""A file that cannot be written ends the session in one line naming it; nothing written before is lost
(issue 29: "a log folder that disappears, a full disk, an unwritable file").

The full disk is a real one: a tmpfs of a few KiB mounted for the test (root only; skipped otherwise). A
session log deleted while it is open is put back at its path from the open file before the estimator stops.
"""

import os
import re
import subprocess
import time

import pytest

from graph_helpers import exe
from irldc_core import experience_log as xlog
from irldc_ros import messages as m
from irldc_ros_base import topics

pytestmark = [pytest.mark.ros]


@pytest.fixture
def small_disk(tmp_path):
    """``make(size)``: a folder on a tmpfs of ``size`` (``"8k"``), unmounted after the test."""
    mounted = []

    def make(size):
        where = tmp_path / f"disk-{len(mounted)}"
        where.mkdir()
        done = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(where)],
                              capture_output=True, text=True)
        if done.returncode != 0:
            pytest.skip(f"a small disk needs a tmpfs mount (root): {done.stderr.strip()}")
        mounted.append(where)
        return where

    yield make
    for where in mounted:
        subprocess.run(["umount", "-l", str(where)], check=False)


def record(step):
    return m.Experience(step, step % 100, step % 5, (step + 1) % 100, (1, -1, 0)[step % 3], m.OWN)


def fill(log, first=0, limit=10_000):
    """Append records until the log fails; the steps appended and the error."""
    for step in range(first, first + limit):
        try:
            log.append_experience(record(step))
        except xlog.LogWriteError as exc:
            return step - first, exc
    raise AssertionError("the disk never filled")


def test_a_full_disk_stops_the_log_in_one_error_naming_it_and_every_line_before_stays(small_disk):
    log = xlog.ExperienceLog.create(small_disk("8k"), {"domain_sha256": "abc"})
    written, exc = fill(log)
    assert str(exc).startswith(f"[Errno 28] cannot append a record: No space left on device (ENOSPC)")
    assert exc.filename == str(log.path)
    with pytest.raises(xlog.LogWriteError):                 # stopped: no record is taken after it
        log.append_experience(record(written))
    log.close()                                              # nothing held back to fail again
    loaded = xlog.load(log.path, n_states=100, n_actions=5)
    assert loaded.header["domain_sha256"] == "abc"
    assert loaded.experience == [record(s) for s in range(written)]
    assert loaded.skipped <= 1                               # at most the torn part of the line that failed


def test_a_log_deleted_with_its_folder_is_put_back_whole_before_it_fails(tmp_path):
    log = xlog.ExperienceLog.create(tmp_path / "logs", {"domain_sha256": "abc"})
    for step in range(5):
        log.append_experience(record(step))
    before = log.path.read_bytes()
    os.unlink(log.path)
    os.rmdir(tmp_path / "logs")
    with pytest.raises(xlog.LogWriteError) as caught:
        log.append_experience(record(5))
    assert caught.value.filename == str(log.path)
    assert "deleted with its folder while the estimator wrote it; restored there with every line" in str(caught.value)
    assert log.path.read_bytes() == before                   # the record that came is not in it: not taken
    with pytest.raises(xlog.LogWriteError):
        log.check()


def test_a_log_replaced_by_another_file_is_put_back_beside_it_and_the_other_file_kept(tmp_path):
    log = xlog.ExperienceLog.create(tmp_path, {"domain_sha256": "abc"})
    log.append_experience(record(0))
    before = log.path.read_bytes()
    os.unlink(log.path)
    log.path.write_bytes(b"someone else's file\n")
    with pytest.raises(xlog.LogWriteError, match="replaced by another file"):
        log.check()
    assert log.path.read_bytes() == b"someone else's file\n"
    assert (tmp_path / f"{log.path.name}.restored-1").read_bytes() == before


def session(out, *args, timeout=120):
    return subprocess.Popen([exe("irldc-session"), "--out", str(out), "--no-progress", "--timeout", "90", *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def wait_for_log(out, lines=1, timeout=60):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        logs = sorted((out / "logs").glob("session-*.jsonl"))
        if logs and logs[-1].read_bytes().count(b"\n") >= lines:
            return logs[-1]
        time.sleep(0.1)
    raise AssertionError(f"no session log of {lines} lines in {out / 'logs'}")


def one_line(proc, timeout=120):
    stdout, stderr = proc.communicate(timeout=timeout)
    assert "Traceback" not in stdout + stderr, stderr
    lines = [line for line in stderr.splitlines() if line.startswith("irldc-session: ")]
    assert len(lines) == 1, stderr          # (in one process the nodes warnings come too)
    return proc.returncode, lines[0]


@pytest.mark.timeout(240)
@pytest.mark.parametrize("mode", [[], ["--processes"]], ids=["one process", "processes"])
def test_the_logs_folder_deleted_mid_session_is_restored_and_the_session_stops_saying_so(ros_domain, tmp_path, mode):
    out = tmp_path / "s"
    proc = session(out, "--budget", "2000", *mode)
    log = wait_for_log(out, lines=3)
    for path in (out / "logs").iterdir():
        path.unlink()
    (out / "logs").rmdir()
    code, line = one_line(proc)
    assert code == 1
    assert f"{log}: deleted with its folder while the estimator wrote it; restored there with every line" in line
    loaded = xlog.load(log, n_states=100, n_actions=5)       # whole again, every line valid
    assert loaded.skipped == 0 and len(loaded.events) >= 2
    assert not (out / "run.json").exists()                   # an unfinished session: it may be run into again


@pytest.mark.timeout(120)
# which file of the bag meets the full disk first (its MCAP or its metadata.yaml, rewritten whole at each full
# flush) is the disk's timing; the line names that one
@pytest.mark.parametrize("bag, problem", [(["--no-bag"], r"logs/session-"),
                                          ([], r"bag/(bag\.mcap|metadata\.yaml): cannot write the bag")])
def test_a_full_disk_in_one_process_is_one_line_naming_the_file(ros_domain, small_disk, bag, problem):
    out = small_disk("8k") / "s"
    code, line = one_line(session(out, "--budget", "100", *bag))
    assert code == 1
    assert line.startswith(f"irldc-session: {out}/") and re.search(problem, line), line
    assert "No space left on device (ENOSPC)" in line


@pytest.mark.timeout(180)
def test_a_disk_that_fills_mid_session_in_separate_processes_is_one_line_naming_the_file(ros_domain, small_disk):
    disk = small_disk("4m")
    out = disk / "s"
    proc = session(out, "--processes", "--budget", "2000")
    wait_for_log(out, lines=3)
    subprocess.run(["dd", "if=/dev/zero", f"of={disk / 'filler'}", "bs=4k"], capture_output=True)
    code, line = one_line(proc)
    assert code == 1
    assert line.startswith("irldc-session: ") and f"{out}/" in line and "No space left on device (ENOSPC)" in line
    assert xlog.load(wait_for_log(out)).header.get("kind") == "session"     # what was written stays readable


@pytest.mark.timeout(120)
def test_an_estimator_whose_disk_fills_exits_in_one_line_and_its_log_stays_readable(nodes, probe, small_disk):
    logs = small_disk("8k")
    est = nodes.start("reward_estimator", {"log_dir": logs, "resume": False, "batch": 100_000})
    pub = probe.publisher(topics.EXPERIENCE)
    probe.wait_matched(pub)
    step = 0
    deadline = time.monotonic() + 60
    while est.poll() is None and time.monotonic() < deadline:
        pub.publish(m.pack_experience(record(step)))
        step += 1
        time.sleep(0.002)
    assert est.wait(timeout=30) == 1
    text = nodes.log(est)
    assert "Traceback" not in text
    path = next(logs.glob("session-*.jsonl"))
    assert text.strip().splitlines()[-1].startswith(f"reward_estimator: {path}: cannot append a record: "
                                                    "No space left on device (ENOSPC)")
    loaded = xlog.load(path, n_states=100, n_actions=5)
    assert loaded.experience == [record(s) for s in range(len(loaded.experience))] and loaded.experience
