"""The headless session (irldc-session): the simulated teacher teaches the grid style over real DDS."""

import json
import subprocess

import pytest

from domain_processes import assert_node_log, processes_on_domain
from graph_helpers import exe
from style_checks import GRID_LIMIT, assert_style_learned, grid_scorer

GRID_FEATURES = ["ground", "puddle", "grass", "obstacle", "goal"]

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def run_session(tmp_path, *args):
    out = tmp_path / "session"
    result = subprocess.run([exe("irldc-session"), "--out", str(out), "--no-progress", "--seed", "0", *args],
                            capture_output=True, text=True, timeout=400)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    run = json.loads((out / "run.json").read_text())
    assert run["records_missed_by_estimator"] == 0, result.stdout[-3000:]     # every record reached the estimator
    return out, result, run


def recorded_experience(log_dir):
    """Experience records in the session log so far (the estimator fsyncs each as it comes)."""
    from irldc_core.experience_log import latest_session
    path = latest_session(log_dir)
    return 0 if path is None else path.read_bytes().count(b'"kind": "experience"')


@pytest.mark.timeout(430)      # run_session bounds the session at 400 s
def test_separate_processes_teach_the_grid_style_to_a_normalised_score_of_090(ros_domain, tmp_path):
    out, result, run = run_session(tmp_path, "--processes", "--budget", "120")
    assert run["final"]["normalised_score"] >= 0.9
    assert run["final"]["critiques"] == 120             # every critique the teacher gave was recorded
    assert "teacher" in result.stdout and "random" in result.stdout and "final normalised score" in result.stdout
    nodes = ("learner", "reward_estimator", "simulated_teacher")
    for node in nodes:
        assert_node_log(out / f"{node}.log", node, nodes)   # each ran as its own process
    assert processes_on_domain(ros_domain) == []         # and none is left behind
    assert_style_learned(run["final"]["theta"], GRID_FEATURES, scorer=grid_scorer(), data_limit=GRID_LIMIT)
    assert_the_live_estimate_is_its_logs_replay(out / "logs", run)


def assert_the_live_estimate_is_its_logs_replay(log_dir, run):
    """The estimator fitted exactly where §6's schedule says — after every batch of 10 learner steps and at
    the mode changes, never in between (a final request made while it still read the records would fit
    part of a batch early) — and one Estimator fed the logged stream in order reaches the live θ bit for bit."""
    from irldc_core import experience_log as xlog
    from irldc_core.estimator import PARAMETERS, Estimator, ModeChange
    from irldc_ros.worlds import load_world

    loaded = xlog.load(xlog.latest_session(log_dir))
    world = load_world(loaded.header["domain_file"])
    est = Estimator(world.mdp, {spec.name: loaded.header["parameters"][spec.name] for spec in PARAMETERS})
    fitted_at = []
    for ev in loaded.events:
        update = est.mode(ModeChange(ev[1], ev[2])) if ev[0] == "mode" else est.add(ev[1])
        if update is not None:
            fitted_at.append(update.records)
    demonstrations = sum(1 for ev in loaded.events if ev[0] != "mode" and ev[1].source == 0)
    assert demonstrations == run["demo_steps"] == run["demonstrations"]   # not one more when a state overtook a record
    assert [u.records for u in loaded.updates] == fitted_at
    assert est.update("end of the session") is None             # the live session's final request fitted nothing new
    assert est.theta.tolist() == run["final"]["theta"]


@pytest.mark.timeout(430)      # run_session bounds the session at 400 s
def test_one_process_session_with_a_score_threshold_ends_when_the_teacher_is_satisfied(ros_domain, tmp_path):
    _, result, run = run_session(tmp_path, "--budget", "300", "--satisfied-at", "0.95", "--point", "B2")
    assert run["final"]["normalised_score"] >= 0.9
    assert_style_learned(run["final"]["theta"], GRID_FEATURES, scorer=grid_scorer(), data_limit=GRID_LIMIT)
    assert run["final"]["critiques"] < 300


def test_ctrl_c_stops_the_session_and_every_node_process(ros_domain, tmp_path):
    import signal
    import time

    out = tmp_path / "session"
    # a budget it cannot spend while the test waits: it must stop because of the Ctrl-C, not finish
    proc = subprocess.Popen([exe("irldc-session"), "--processes", "--out", str(out), "--no-progress",
                             "--budget", "100000"],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        deadline = time.monotonic() + 120
        # the session, its recorder and the 3 nodes
        while len(processes_on_domain(ros_domain)) < 5 and time.monotonic() < deadline:
            time.sleep(0.2)
        assert len(processes_on_domain(ros_domain)) == 5, processes_on_domain(ros_domain)
        while not recorded_experience(out / "logs") and time.monotonic() < deadline:   # mid-session
            time.sleep(0.2)
        assert recorded_experience(out / "logs"), "the session never recorded an experience"
        proc.send_signal(signal.SIGINT)
        output, _ = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130 and "interrupted" in output
    assert processes_on_domain(ros_domain) == []


@pytest.mark.timeout(430)
def test_budget_mode_through_the_graph_requests_fewer_critiques_than_it_makes_decisions(ros_domain, tmp_path):
    # seed 3: its posterior settles within the budget (seed 0 still asks at nearly every decision by 40).
    # With a budget of 60 one CI run on 16 Dec asked at 60 of 60 decisions (other runs: 60 of 73–120);
    # 100 critiques leave it room (100 of 117–129 in three runs).
    _, result, run = run_session(tmp_path, "--exploration", "active", "--ask-threshold", "0.1", "--budget", "100",
                                 "--seed", "3")
    assert 0 < run["critiques_requested"] < run["decisions"]
    assert run["final"]["critiques"] <= run["critiques_requested"]      # the teacher answers only where asked
    assert f"critiques requested at {run['critiques_requested']} of {run['decisions']} decisions" in result.stdout
    assert run["final"]["normalised_score"] >= 0.9


@pytest.mark.parametrize("args, problem", [
    (["--ask-threshold", "0.1"], "--ask-threshold needs --exploration active"),
    (["--ask-threshold", "nan", "--exploration", "active"], "outside 0..16 (a number of bits)"),
    (["--ask-threshold", "abc", "--exploration", "active"], "'abc' is not a number of bits"),
    (["--domain-id", "999"], "'999' is outside 0..232 (a ROS 2 domain id)"),
    (["--teacher", "web", "--web-port", "99999"], "'99999' is outside 1..65535 (a TCP port)"),
    (["--budget", "-5"], "--budget -5: must be 1..10000000 critiques"),
    (["--timeout", "-1"], "--timeout -1: must be 0 (never) or more seconds"),
    (["--epsilon", "nan"], "--epsilon: expected a number in 0..0.99, got nan"),
    (["--epsilon", "0.995"], "--epsilon: expected a number in 0..0.99, got 0.995"),
    (["--seed", "-1"], "--seed -1: must be 0..2147483646"),
    (["--batch", "100001"], "--batch: expected an integer in 1..100000, got 100001"),
    (["--reaction-time", "-1"], "--reaction-time -1: must be 0..60 seconds"),
    (["--reaction-time", "nan"], "--reaction-time nan: must be 0..60 seconds"),
    (["--reaction-time", "61"], "--reaction-time 61: must be 0..60 seconds"),
    (["--reaction-time", "x"], "--reaction-time: invalid float value: 'x'"),
    (["--slip", "1"], "--slip 1: must be a probability in [0, 1)"),
    (["--slip", "-0.1"], "--slip -0.1: must be a probability in [0, 1)"),
    (["--slip", "0.1", "--teacher", "keyboard"], "--slip: models the simulated teacher; --teacher keyboard is a "
                                                 "person"),
    (["--teacher", "web", "--web-port", "0"], "'0' is outside 1..65535 (a TCP port)"),
])
def test_arguments_the_graph_cannot_run_are_refused_in_one_line(tmp_path, capsys, args, problem):
    status, err = refused_in_process(capsys, "--out", str(tmp_path / "s"), "--no-progress", *args)
    assert status == 2 and problem in err and "Traceback" not in err


def refused_in_process(capsys, *argv):
    """``(exit status, stderr)`` of ``irldc-session argv`` run in this process: a refusal comes before any node
    or DDS participant (argparse's exits with status 2 too)."""
    from irldc_ros import session
    try:
        status = session.main(list(argv))
    except SystemExit as exc:
        status = exc.code
    return status, capsys.readouterr().err
