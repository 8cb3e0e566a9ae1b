"""The estimator's session log (irldc_core.experience_log): durable lines, append-only, every line validated."""

import json
import os

import pytest

from irldc_core import experience_log as xlog
from irldc_ros.messages import Experience

E1 = Experience(0, 1, 2, 3, 0, 0)
E2 = Experience(1, 3, 4, 3, -1, 1)
SIZES = dict(n_states=100, n_actions=5, n_features=2)


def test_a_log_reloads_its_header_experience_modes_and_updates_in_order(tmp_path):
    log = xlog.ExperienceLog.create(tmp_path, {"domain_sha256": "abc"})
    log.append_experience(E1)
    log.append_mode(0, "learn")
    log.append_update(xlog.Update(1, [0.5, -1.0], -2.0, 0.1))
    log.append_experience(E2)
    log.close()
    loaded = xlog.load(log.path, **SIZES)
    assert loaded.header["domain_sha256"] == "abc"
    assert loaded.experience == [E1, E2]
    assert loaded.updates == [xlog.Update(1, [0.5, -1.0], -2.0, 0.1)]
    assert loaded.events == [("experience", E1), ("mode", 0, "learn"), ("experience", E2)]
    assert loaded.modes == [(0, "learn")]
    assert loaded.warnings == [] and loaded.skipped == 0
    with pytest.raises(ValueError, match="mode"):
        xlog.ExperienceLog(log.path).append_mode(3, "dance")


def test_a_torn_last_line_is_set_aside_never_truncated(tmp_path):
    log = xlog.ExperienceLog.create(tmp_path, {})
    log.append_experience(E1)
    log.close()
    torn = b'{"kind": "experience", "st'
    with open(log.path, "ab") as f:
        f.write(torn)
    before = log.path.read_bytes()
    loaded = xlog.load(log.path)
    assert log.path.read_bytes() == before                      # load only reads
    assert loaded.experience == [E1] and loaded.skipped == 1 and "torn last line" in loaded.warnings[0]
    again = xlog.ExperienceLog(log.path)                        # appending sets the torn bytes aside
    again.append_experience(E2)
    again.close()
    assert again.set_aside == log.path.with_name(log.path.name + ".torn-1")
    assert again.set_aside.read_bytes() == torn
    after = log.path.read_bytes()
    assert after.startswith(before)                             # nothing was cut: the log only grew
    loaded = xlog.load(log.path)
    assert loaded.experience == [E1, E2] and loaded.warnings == [] and loaded.skipped == 0
    assert loaded.set_aside == [str(again.set_aside)]
    with open(log.path, "ab") as f:                             # torn again: a second copy
        f.write(b'{"kind": "upd')
    xlog.ExperienceLog(log.path).close()
    assert log.path.with_name(log.path.name + ".torn-2").read_bytes() == b'{"kind": "upd'


def test_a_header_only_log_or_a_complete_last_record_without_newline_is_kept(tmp_path):
    path = tmp_path / "session-x.jsonl"
    header = json.dumps({"kind": "session", "domain_sha256": "d" * 64}).encode()
    path.write_bytes(header)                                    # header only, no newline
    loaded = xlog.load(path)
    assert path.read_bytes() == header and loaded.header["domain_sha256"] == "d" * 64
    path.write_bytes(header + b"\n" + json.dumps(dict(kind="experience", **E1._asdict())).encode())
    loaded = xlog.load(path)
    assert loaded.experience == [E1] and "without its newline: used" in loaded.warnings[0]
    log = xlog.ExperienceLog(path)
    log.append_experience(E2)
    log.close()
    assert log.set_aside is None and xlog.load(path).experience == [E1, E2]


BAD_LINES = [
    dict(kind="experience", **dict(E2._asdict(), step=10 ** 30)),
    dict(kind="experience", **dict(E2._asdict(), state=500)),
    dict(kind="experience", **dict(E2._asdict(), state=-1)),
    dict(kind="experience", **dict(E2._asdict(), next_state=100)),
    dict(kind="experience", **dict(E2._asdict(), action=5)),
    dict(kind="experience", **dict(E2._asdict(), critique=5)),
    dict(kind="experience", **dict(E2._asdict(), source=2)),
    dict(kind="experience", **dict(E2._asdict(), step="3")),
    dict(kind="experience", **dict(E2._asdict(), step=True)),
    dict(kind="update", records=10 ** 30, theta=[0.0, 0.0], log_likelihood=-1.0, seconds=0.1),
    dict(kind="update", records=50, theta=[0.0, 0.0], log_likelihood=-1.0, seconds=0.1),  # fewer lines before
    dict(kind="update", records=1, theta=[0.0], log_likelihood=-1.0, seconds=0.1),
    dict(kind="update", records=1, theta=[1e308, 0.0], log_likelihood=-1.0, seconds=0.1),
    dict(kind="update", records=1, theta="00", log_likelihood=-1.0, seconds=0.1),
    dict(kind="update", records=1, theta=[0.0, 0.0], log_likelihood="x", seconds=0.1),
    dict(kind="update", records=1, theta=[0.0, 0.0], log_likelihood=-1.0, seconds=-1),
    dict(kind="mode", step=10 ** 30, mode="learn"),
    dict(kind="mode", step=3, mode="dance"),
    dict(kind="session", id="late"),
    dict(kind="nope"),
    [1, 2, 3],
]
RAW_BAD_LINES = [
    b'{"kind": "update", "records": 1, "theta": [NaN, 0], "log_likelihood": -1, "seconds": 0}',
    b'{"kind": "experience", "step": ' + b"9" * 5000 + b"}",
    b"[" * 100000 + b"]" * 100000,
    b"\xff\xfe not utf-8",
    b"not json",
    b"",
]


def test_every_bad_line_is_skipped_counted_and_never_fatal(tmp_path):
    log = xlog.ExperienceLog.create(tmp_path, {"domain_sha256": "abc"})
    log.append_experience(E1)
    log.close()
    with open(log.path, "ab") as f:
        for obj in BAD_LINES:
            f.write(json.dumps(obj).encode() + b"\n")
        for raw in RAW_BAD_LINES:
            f.write(raw + b"\n")
    log = xlog.ExperienceLog(log.path)
    log.append_experience(E2)
    log.append_update(xlog.Update(2, [1.0, -1.0], -3.0, 0.2))
    log.close()
    loaded = xlog.load(log.path, **SIZES)
    assert loaded.experience == [E1, E2]
    assert loaded.updates == [xlog.Update(2, [1.0, -1.0], -3.0, 0.2)]
    assert loaded.skipped == len(BAD_LINES) + len(RAW_BAD_LINES)
    shown = loaded.warnings[:xlog.MAX_WARNINGS]
    assert all(": line " in w and w.endswith("skipped") and "\n" not in w and len(w) < 400 for w in shown)
    assert "line 3: step 1e+30 outside 0..2147483647" in loaded.warnings[0]
    assert "state 500 outside 0..99" in loaded.warnings[1]
    assert loaded.warnings[-1].endswith(f"{loaded.skipped - xlog.MAX_WARNINGS} more bad lines skipped")
    # without the domain's sizes only the int32 ranges and the kinds are checked
    assert len(xlog.load(log.path).experience) == 2 + 3      # state 500, next_state 100, action 5 pass


def test_reloading_reads_well_formed_records_without_parsing_them_as_json(tmp_path, monkeypatch):
    """The reload's fast path: a well-formed experience line is matched, not json-parsed (its cost is measured by
    benchmarks/bench_scale.py: 10⁶ log lines, docs/GUIDE.md, "Bad input: one line, nothing lost"; a
    wall-clock ratio here flaked under load)."""
    path = tmp_path / "session-big.jsonl"
    line = json.dumps(dict(kind="experience", **E1._asdict())).encode() + b"\n"
    n = 100_000
    lines = [line.replace(b'"step": 0', b'"step": %d' % i) for i in range(n)]
    path.write_bytes(json.dumps({"kind": "session"}).encode() + b"\n" + b"".join(lines) + b'{"kind": "mode"}\n')
    parsed = []
    real = json.loads
    monkeypatch.setattr(xlog.json, "loads", lambda raw, *a, **k: parsed.append(raw) or real(raw, *a, **k))
    loaded = xlog.load(path, **SIZES)
    assert len(loaded.experience) == n and [e.step for e in loaded.experience[::25_000]] == [0, 25_000, 50_000, 75_000]
    assert len(parsed) == 2              # the header and the odd line out: every record took the fast path


def test_a_fifo_is_not_read(tmp_path):
    fifo = tmp_path / "session-f.jsonl"
    os.mkfifo(fifo)
    with pytest.raises(ValueError, match="not a regular file"):
        xlog.load(fifo)
    assert xlog.latest_session(tmp_path) is None


def test_a_damaged_record_costs_that_record_not_the_updates_after_it(tmp_path):
    """One experience line damaged on disk after it was written: the update lines after it still count, so a
    resumed estimator starts from the log's last θ, not from θ = 0."""
    log = xlog.ExperienceLog.create(tmp_path, {"domain_sha256": "abc"})
    records = [xlog.Experience(i, i, 0, i + 1, 1, 1) for i in range(6)]
    for e in records[:3]:
        log.append_experience(e)
    log.append_update(xlog.Update(3, [0.5, 0.5], -2.0, 0.1))
    for e in records[3:]:
        log.append_experience(e)
    log.append_update(xlog.Update(6, [1.0, -1.0], -3.0, 0.2))
    log.close()
    lines = log.path.read_bytes().split(b"\n")
    lines[2] = lines[2].replace(b'"state"', b'"stat\xc3\xa9"')          # record 1's key misspelt
    log.path.write_bytes(b"\n".join(lines))
    loaded = xlog.load(log.path, **SIZES)
    assert loaded.experience == records[:1] + records[2:] and loaded.skipped == 1
    assert [(u.records, u.theta) for u in loaded.updates] == [(2, [0.5, 0.5]), (5, [1.0, -1.0])]
    # a bad line of another kind is no record lost: an update claiming one more than was read is refused
    lines[2] = b'{"kind": "mode", "step": "x"}'
    log.path.write_bytes(b"\n".join(lines))
    loaded = xlog.load(log.path, **SIZES)
    assert loaded.updates == [] and loaded.skipped == 3


def test_each_session_gets_its_own_file_and_the_latest_is_found(tmp_path):
    first = xlog.ExperienceLog.create(tmp_path, {})
    second = xlog.ExperienceLog.create(tmp_path, {})
    assert first.path != second.path
    assert xlog.latest_session(tmp_path) == second.path


def test_lines_written_otherwise_read_the_same_as_the_logs_own(tmp_path):
    path = tmp_path / "session-o.jsonl"
    own = json.dumps(dict(kind="experience", **E2._asdict())).encode()
    other = json.dumps(dict(reversed(list(dict(kind="experience", **E2._asdict()).items()))), indent=None,
                       separators=(",", ":")).encode()
    path.write_bytes(own + b"\n" + other + b"\r\n" + own.replace(b'"step": 1', b'"step": 01') + b"\n")
    loaded = xlog.load(path, **SIZES)
    assert loaded.experience == [E2, E2] and loaded.skipped == 1          # 01 is not JSON


def _create_at_barrier(directory, barrier, queue):
    barrier.wait(30)
    log = xlog.ExperienceLog.create(directory, {})
    queue.put(str(log.path))
    log.close()


def test_two_estimators_starting_together_never_get_one_log(tmp_path):
    """The log is created exclusively (O_EXCL): two processes creating a session in the same second in one
    directory get two files (before, they shared one in most tries)."""
    import multiprocessing

    ctx = multiprocessing.get_context("fork")
    for i in range(20):
        barrier, queue = ctx.Barrier(2), ctx.Queue()
        procs = [ctx.Process(target=_create_at_barrier, args=(tmp_path / str(i), barrier, queue)) for _ in range(2)]
        for p in procs:
            p.start()
        for p in procs:
            p.join(30)
        assert [p.exitcode for p in procs] == [0, 0]
        assert len({queue.get(timeout=5), queue.get(timeout=5)}) == 2


def test_a_log_open_for_appending_is_not_opened_by_a_second_writer(tmp_path):
    log = xlog.ExperienceLog.create(tmp_path, {})
    with pytest.raises(xlog.LogInUse, match="in use by another estimator"):
        xlog.ExperienceLog(log.path)
    log.close()
    xlog.ExperienceLog(log.path).close()                      # closed (or its process gone): free again


def test_the_latest_session_of_a_node_is_its_own(tmp_path):
    mine = xlog.ExperienceLog.create(tmp_path, {"node": "/robot2/reward_estimator"})
    old = xlog.ExperienceLog.create(tmp_path, {})                           # no node: the root estimator's
    theirs = xlog.ExperienceLog.create(tmp_path, {"node": "/robot1/reward_estimator"})
    for log in (mine, old, theirs):
        log.close()
    assert xlog.latest_session(tmp_path) == theirs.path
    assert xlog.latest_session(tmp_path, node="/robot2/reward_estimator") == mine.path
    assert xlog.latest_session(tmp_path, node="/reward_estimator") == old.path
    assert xlog.latest_session(tmp_path, node="/robot3/reward_estimator") is None
    empty = tmp_path / "session-99999999T999999-000.jsonl"        # newest, no header yet (or killed before it)
    empty.write_bytes(b"")
    assert xlog.latest_session(tmp_path, node="/robot2/reward_estimator") == mine.path    # nobody's
    unreadable = tmp_path / "session-99999999T999999-001.jsonl"               # newest, header unreadable
    unreadable.write_bytes(b"\xff\n")
    assert xlog.latest_session(tmp_path, node="/robot2/reward_estimator") == unreadable   # reported, not skipped


@pytest.mark.parametrize("make, problem", [(lambda p: p.write_text("x"), "not a directory"),
                                           (lambda p: None, None)])
def test_a_log_dir_that_cannot_be_one_is_a_configuration_error(tmp_path, make, problem):
    from irldc_core.failures import ConfigError

    target = tmp_path / "logs"
    make(target)
    if problem is None:                                  # under a file: cannot be created
        target = tmp_path / "file"
        target.write_text("x")
        target, problem = target / "logs", "cannot be created"
    with pytest.raises(ConfigError, match=f"log_dir {target}: {problem}"):
        xlog.ExperienceLog.create(target, {})
