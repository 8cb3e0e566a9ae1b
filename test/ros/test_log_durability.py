"""The session log is durable when ``append`` returns (irldc_core.experience_log, ARCHITECTURE.md "Durability").

Two checks, each failing if a part of "written, flushed and fsync-ed" goes: a second
process sees every acknowledged record the moment ``append`` returns, also after the
writer is SIGKILLed mid-stream; and every append ends in an ``os.fsync`` of the log that
covers the whole line (a spy around the real ``os.fsync``: the disk sync still happens).
"""

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

from irldc_core import experience_log as xlog
from irldc_ros.messages import Experience

WRITER = r"""
import sys
from irldc_core import experience_log as xlog
from irldc_ros.messages import Experience
log = xlog.ExperienceLog.create(sys.argv[1], {"domain_sha256": "abc"})
print(log.path, flush=True)
for step in range(100000):
    sys.stdin.readline()                    # one record per word from the test
    log.append_experience(Experience(step, step % 100, step % 5, (step + 1) % 100, (1, -1, 0)[step % 3], 1))
    print(step, flush=True)                 # the acknowledgement: append has returned
"""


def experience_lines(path):
    return [json.loads(line) for line in path.read_bytes().split(b"\n")[1:] if line.strip()]


def test_every_acknowledged_record_is_visible_to_another_process_and_survives_sigkill(tmp_path):
    writer = subprocess.Popen([sys.executable, "-c", WRITER, str(tmp_path)], stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, text=True, bufsize=1)
    try:
        path = Path(writer.stdout.readline().strip())
        for expected in range(45):
            writer.stdin.write("next\n")
            writer.stdin.flush()
            acked = int(writer.stdout.readline())
            assert acked == expected
            # Read right after the acknowledgement, by this (another) process: the record is there, whole.
            lines = experience_lines(path)
            assert len(lines) == acked + 1 and lines[-1]["step"] == acked
        # A writer killed while it waits to append the next record loses none it acknowledged.
        writer.send_signal(signal.SIGKILL)
        writer.wait(timeout=10)
    finally:
        if writer.poll() is None:
            writer.kill()
            writer.wait()
    loaded = xlog.load(path, n_states=100, n_actions=5, n_features=2)
    assert [e.step for e in loaded.experience] == list(range(45))
    assert loaded.warnings == [] and loaded.skipped == 0
    assert loaded.header["domain_sha256"] == "abc"


def test_every_append_is_fsynced_before_it_returns(tmp_path, monkeypatch):
    synced = []
    real_fsync = os.fsync

    def spy(fd):
        real_fsync(fd)
        synced.append((os.fstat(fd).st_ino, os.fstat(fd).st_size))

    monkeypatch.setattr(os, "fsync", spy)
    log = xlog.ExperienceLog.create(tmp_path, {"domain_sha256": "abc"})
    inode = log.path.stat().st_ino
    appends = [lambda: log.append_experience(Experience(0, 1, 2, 3, 1, 1)),
               lambda: log.append_mode(0, "learn"),
               lambda: log.append_update(xlog.Update(1, [0.5, -1.0], -2.0, 0.1))]
    for append in [lambda: None] + appends:          # the header line, then one of each record
        append()
        assert synced, "no fsync"
        assert synced[-1] == (inode, log.path.stat().st_size), "the last fsync does not cover the last line"
        synced.clear()
    log.close()
