"""``collect_transitions`` never truncates the robot's triplet log (review 5, D5): without ``resume:=true`` a log
that already holds triplets is refused in one line, and a resumed log that was not there yet gets its header."""

import signal
import subprocess
import time

import pytest

from rosgraph import executable

pytestmark = [pytest.mark.ros]


def collector(log, model, *params):
    return [executable("epuck_sim", "collect_transitions"), "--ros-args", "-p", "use_sim_time:=true",
            "-p", f"log:={log}", "-p", f"model:={model}", *(a for p in params for a in ("-p", p))]


def test_a_log_holding_triplets_is_refused_without_resume_and_kept(ros_domain, tmp_path):
    log, model = tmp_path / "triplets.csv", tmp_path / "model.npz"
    logged = "# arena_a 0123\n# state,action,next_state\n3,1,4\n4,0,4\n"
    log.write_text(logged)
    run = subprocess.run(collector(log, model), capture_output=True, text=True, timeout=60)
    assert run.returncode == 2, run.stdout + run.stderr
    assert run.stderr.strip().splitlines() == [
        f"collect_transitions: parameter log: {log} already holds 2 logged line(s): set resume:=true to continue "
        "it, or choose another file"]
    assert log.read_text() == logged and not model.exists()


@pytest.mark.parametrize("resume, before", [("true", None), ("false", "# arena_a 0123\n")])
def test_a_new_or_header_only_log_is_started_with_its_header(ros_domain, tmp_path, resume, before):
    log, model = tmp_path / "triplets.csv", tmp_path / "model.npz"
    if before is not None:
        log.write_text(before)          # a header only: nothing logged, so nothing is lost in starting it anew
    proc = subprocess.Popen(collector(log, model, f"resume:={resume}", "actions:=5"),
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        deadline = time.monotonic() + 60
        while not (log.exists() and log.read_text().count("\n") >= 2) and time.monotonic() < deadline:
            assert proc.poll() is None, proc.communicate()[0]
            time.sleep(0.1)
        proc.send_signal(signal.SIGINT)          # no sim: nothing is collected; Ctrl-C writes the (empty) model
        out, _ = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, out
    lines = log.read_text().splitlines()
    assert lines[0].startswith("# arena_a ") and lines[1] == "# state,action,next_state" and len(lines) == 2, lines


def test_a_model_that_exists_is_not_replaced_by_a_new_collection(ros_domain, tmp_path):
    log, model = tmp_path / "triplets.csv", tmp_path / "model.npz"
    model.write_bytes(b"an earlier model")
    run = subprocess.run(collector(log, model), capture_output=True, text=True, timeout=60)
    assert run.returncode == 2, run.stdout + run.stderr
    assert run.stderr.strip().splitlines() == [
        f"collect_transitions: parameter model: {model} exists (sessions may plan on it): choose another file, "
        "or resume:=true to bring it up to date with its log"]
    assert model.read_bytes() == b"an earlier model" and not log.exists()


def test_a_fifo_or_folder_at_the_log_path_is_one_line_not_a_hang(ros_domain, tmp_path):
    import os

    fifo = tmp_path / "triplets.csv"
    os.mkfifo(fifo)
    for log in (fifo, tmp_path):
        run = subprocess.run(collector(log, tmp_path / "model.npz"), capture_output=True, text=True, timeout=60)
        assert run.returncode == 2, run.stdout + run.stderr
        assert run.stderr.strip().splitlines() == [
            f"collect_transitions: parameter log: {log}: not a regular file"], run.stderr


def test_a_model_path_numpy_would_rename_is_refused(ros_domain, tmp_path):
    run = subprocess.run(collector(tmp_path / "triplets.csv", tmp_path / "model"), capture_output=True, text=True,
                         timeout=60)
    assert run.returncode == 2 and run.stderr.strip().splitlines() == [
        f"collect_transitions: parameter model: {tmp_path / 'model'}: must end in .npz"], run.stderr
