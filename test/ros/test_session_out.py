"""``irldc-session --out``: an earlier session's results are never overwritten, and a refused session leaves
no session log (docs/GUIDE.md, "Sessions"; review 5, D5, D11, D12)."""

import json
import subprocess

import pytest

from graph_helpers import exe

pytestmark = [pytest.mark.ros]


@pytest.fixture(autouse=True)
def process_log_level():
    """A session run in this process sets the process's default log level (``--log-level warn`` for its nodes):
    put back after each test, or the next file in this worker loses its INFO lines (the player's 'played ...')."""
    import rclpy.logging
    before = rclpy.logging.get_logger_effective_level("")
    yield
    rclpy.logging.set_logger_level("", before)


def session(out, *args, timeout=60):
    return subprocess.run([exe("irldc-session"), "--out", str(out), "--no-progress", *args],
                          capture_output=True, text=True, timeout=timeout)


def refused(capsys, out, *args):
    """``(exit status, stderr)`` of the same command run in this process (a refusal comes before any node; the
    program's own process refuses in test_session_real_robot's flag checks and the sessions below)."""
    from test_session import refused_in_process
    return refused_in_process(capsys, "--out", str(out), "--no-progress", *args)


def session_logs(out):
    return sorted((out / "logs").glob("session-*.jsonl"))


def test_a_folder_holding_a_finished_session_is_refused_and_its_results_kept(tmp_path, capsys):
    out = tmp_path / "s1"
    (out / "logs").mkdir(parents=True)
    earlier = {"run.json": b'{"final": {"normalised_score": 0.97}}\n', "learner.log": b"[INFO] [learner]: earlier\n",
               "logs/session-20261201T000000-000.jsonl": b'{"kind": "session"}\n'}
    for name, data in earlier.items():
        (out / name).write_bytes(data)
    status, err = refused(capsys, out, "--processes", "--budget", "10")
    assert status == 2, err
    assert err.strip().splitlines() == [f"irldc-session: --out {out}: holds an earlier session's results (run.json); "
                                        "choose another --out or remove it"], err
    assert {name: (out / name).read_bytes() for name in earlier} == earlier      # nothing rewritten
    assert sorted(p.name for p in out.iterdir()) == ["learner.log", "logs", "run.json"]   # no node was started


def test_with_collect_a_folder_holding_the_robots_triplets_is_refused(tmp_path, capsys):
    out = tmp_path / "b"
    (out / "transitions").mkdir(parents=True)
    triplets = b"# arena_b 0123\n# state,action,next_state\n3,1,4\n4,0,4\n"
    (out / "transitions" / "triplets.csv").write_bytes(triplets)
    status, err = refused(capsys, out, "--domain", "arena_b", "--collect", "5", "--budget", "1")
    assert status == 2, err
    assert f"--out {out}: holds an earlier session's results (transitions/triplets.csv, 2 triplets)" in err
    assert (out / "transitions" / "triplets.csv").read_bytes() == triplets
    assert not (out / "sim.log").exists() and not (out / "collect_transitions.log").exists()


@pytest.mark.timeout(240)
def test_an_unfinished_folder_is_run_into_again_and_its_node_logs_appended_to(ros_domain, tmp_path):
    # No run.json: an earlier session there was interrupted. Its session log stays, its node log is kept.
    out = tmp_path / "unfinished"
    (out / "logs").mkdir(parents=True)
    old_log = out / "logs" / "session-20261201T000000-000.jsonl"
    old_log.write_bytes(b'{"kind": "session"}\n')
    earlier = "[INFO] [0.0] [learner]: the interrupted session's line\n"
    (out / "learner.log").write_text(earlier)
    (out / "bag").mkdir()
    (out / "bag" / "metadata.yaml").write_text("the interrupted session's bag\n")
    result = session(out, "--processes", "--budget", "10", timeout=200)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    assert json.loads((out / "run.json").read_text())["final"]["critiques"] == 10
    text = (out / "learner.log").read_text()
    assert text.startswith(earlier) and "learner started again" in text
    assert "[learner]: learner on grid_10x10" in text[len(earlier):]          # this session's lines follow
    assert old_log.read_bytes() == b'{"kind": "session"}\n' and len(session_logs(out)) == 2
    assert (out / "bag" / "metadata.yaml").read_text() == "the interrupted session's bag\n"    # kept
    assert json.loads((out / "run.json").read_text())["bag"] == str(out / "bag-2")


@pytest.mark.parametrize("args, problem", [
    (["--satisfied-at", "nan"], "--satisfied-at nan: must be a normalised score in -1e+09..2"),
    (["--satisfied-at", "3"], "--satisfied-at 3: must be a normalised score in -1e+09..2"),
    (["--satisfied-at=-2e9"], "--satisfied-at -2e+09: must be a normalised score in -1e+09..2"),
    (["--step-period", "-1"], "--step-period -1: must be 0..60 seconds"),
    (["--critique-window", "inf"], "--critique-window inf: must be 0..60 seconds"),
    (["--budget", "99999999999999999999"], "--budget 99999999999999999999: must be 1..10000000 critiques"),
    (["--demo-steps", "100001"], "--demo-steps 100001: must be 0..100000 steps"),
    (["--domain", "highway"], "--domain highway: a highway domain"),
])
def test_a_refused_session_names_the_flag_and_leaves_no_session_log(tmp_path, capsys, args, problem):
    from test_session import refused_in_process
    out = tmp_path / "sx"
    status, err = refused_in_process(capsys, "--out", str(out), "--no-progress", *args)
    assert status == 2, err
    assert problem in err and "parameter" not in err and "domain_mode" not in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not out.exists() or session_logs(out) == []


def test_a_highway_domain_is_refused_saying_which_domains_the_session_runs(tmp_path, capsys):
    status, err = refused(capsys, tmp_path / "sx", "--domain", "highway")
    assert status == 2 and "irldc-session runs grid and arena domains" in err


@pytest.mark.parametrize("where, problem", [
    ("/proc/irldc-x", "--out /proc/irldc-x: cannot create the folder /proc/irldc-x: /proc does not take new folders"),
    ("FILE/x", "--out FILE/x: cannot create the folder: FILE is a file"),
])
def test_an_out_folder_that_cannot_be_made_says_why(tmp_path, capsys, where, problem):
    (tmp_path / "afile").write_text("")
    where, problem = (s.replace("FILE", str(tmp_path / "afile")) for s in (where, problem))
    status, err = refused(capsys, where)
    assert status == 2 and err.strip() == f"irldc-session: {problem}", err
    assert "Errno" not in err


def bypass_the_flag_checks(monkeypatch):
    """Let a flag out of a node's range reach the node (as one the plan did not know would)."""
    from irldc_ros import session_plan
    monkeypatch.setattr(session_plan.Plan, "check", lambda self, args: None)


def test_a_node_refusing_its_parameters_in_one_process_comes_before_the_estimators_log(ros_domain, tmp_path,
                                                                                       monkeypatch, capsys):
    from irldc_ros import session
    bypass_the_flag_checks(monkeypatch)
    monkeypatch.setattr(session, "remove_empty_session_logs", lambda *a: None, raising=False)   # the order alone
    out = tmp_path / "s"
    assert session.main(["--out", str(out), "--no-progress", "--budget", "99999999999999999999"]) == 2
    assert "parameter critique_budget" in capsys.readouterr().err
    assert session_logs(out) == []


@pytest.mark.timeout(120)
def test_a_node_process_refusing_its_parameters_is_a_refusal_and_leaves_no_session_log(ros_domain, tmp_path,
                                                                                      monkeypatch, capsys):
    import time
    from irldc_ros import session
    from irldc_ros.supervisor import Children
    bypass_the_flag_checks(monkeypatch)
    # the refusal is read only once the estimator has made its log, as when the machine is slow
    check = Children.check

    def late_check(self, what):
        deadline = time.monotonic() + 60
        while not session_logs(out) and time.monotonic() < deadline:
            time.sleep(0.1)
        check(self, what)
    monkeypatch.setattr(Children, "check", late_check)
    out = tmp_path / "s"
    assert session.main(["--out", str(out), "--no-progress", "--processes", "--step-period", "-1"]) == 2
    err = capsys.readouterr().err
    assert "irldc-session: learner: parameter step_period" in err and str(out / "learner.log") in err
    assert session_logs(out) == []


def test_a_folder_a_running_session_holds_is_refused_to_a_second_one(tmp_path, capsys):
    """Two sessions started together into one --out (two `./project demo` in the same second): the second is
    refused while the first holds the folder's lock, so their logs and run.json never mix."""
    import fcntl

    out = tmp_path / "demo"
    out.mkdir()
    with open(out / ".irldc-session.lock", "a") as held:            # as a running irldc-session holds it
        fcntl.flock(held, fcntl.LOCK_EX | fcntl.LOCK_NB)
        status, err = refused(capsys, out, "--budget", "5")
    assert status == 2
    assert err.strip().splitlines() == [
        f"irldc-session: --out {out}: in use by another irldc-session; choose another --out"]
    assert not (out / "logs").exists() or session_logs(out) == []


def test_a_child_on_the_terminal_that_refuses_is_not_said_to_have_a_log(tmp_path):
    """The keyboard teacher keeps the terminal: its refusal names no log file that was never written."""
    import sys

    from irldc_ros.supervisor import Children

    children = Children(logs=tmp_path)
    proc = children.start("teleop_key", [sys.executable, "-c", "raise SystemExit(2)"], tmp_path / "teleop_key.log",
                          terminal=True)
    proc.wait(timeout=30)
    assert str(children.refused("teleop_key")) == "teleop_key refused its configuration (it wrote to the terminal)"
    assert not (tmp_path / "teleop_key.log").exists()


def test_what_the_session_holds_is_read_from_its_own_log_not_from_the_monitor(tmp_path):
    """run.json's demonstrations come from the session's log (its name is the session's id; the header's "id"
    is null in the file), so a monitor whose reader missed the first records does not make them 0."""
    from types import SimpleNamespace

    from irldc_core import experience_log as xlog
    from irldc_core.estimator import Experience
    from irldc_ros.session_out import session_held

    log = xlog.ExperienceLog.create(tmp_path, {"id": None, "domain": "grid_10x10"})
    for step in range(3):
        log.append_experience(Experience(step, step, 3, step + 1, 0, 0))
    log.append_mode(3, "learn")
    log.append_experience(Experience(4, 4, 3, 5, 1, 1))
    log.close()
    other = xlog.ExperienceLog.create(tmp_path, {"id": None, "domain": "grid_10x10"})    # a later session's log
    other.close()
    missed = SimpleNamespace(demonstrations=0, records=0)
    assert session_held(tmp_path, {"session": log.path.stem}, missed) == (3, 5)
    assert session_held(tmp_path, {"session": "../elsewhere"}, missed) == (0, 0)    # not a log's name: the monitor
