"""Every command the READMEs document runs: a stale one fails here, not in a maintainer's hands.

The commands are read from the READMEs themselves — ``test/bags/README.md`` (recording the
fixture bags, deriving the small and broken ones) and ``src/epuck_sim/models/README.md``
(collecting the shipped §7 model) — and each runs in a short form:

- ``record_fixture.py ARGS --dry-run`` (its ``main``, in this process): parses ARGS, builds ``irldc-session``'s plan and every
  node's parameters as a recording would, prints the command lines, starts nothing;
- ``make_fixtures.py --out TMP`` (its ``main``): writes the derived bags into TMP, byte for byte the checked-in ones;
- ``sim``, ``tracker``, ``collect_transitions`` with the documented parameters (the log and the
  model in TMP): each starts, every documented parameter is one it declares, and Ctrl-C stops
  each with status 0 (the collector then writes the model of what it logged, for arena_a).

``./project run CMD`` is CMD in the environment these tests already run in.
"""

import importlib.util
import re
import shlex
import signal
import subprocess
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BAGS_README = ROOT / "test" / "bags" / "README.md"
MODELS_README = ROOT / "src" / "epuck_sim" / "models" / "README.md"
PROJECT_RUN = ["./project", "run"]
RECORD, MAKE = "test/bags/record_fixture.py", "test/bags/make_fixtures.py"
ROBOT = ("sim", "tracker", "collect_transitions")            # the robot's executables, started together
RUN_TIMEOUT = 60.0


def documented_commands(readme):
    """The argv of each command in ``readme``: a code span or an indented line that starts with
    ``python `` or ``./project run `` (a trailing backslash continues it); placeholders (``...``) skipped."""
    text = re.sub(r"\\\n\s*", " ", readme.read_text())
    spans = re.findall(r"`((?:python|\./project run) [^`]+)`", text)
    blocks = [line.strip() for line in text.splitlines() if re.match(r" {4}(python|\./project run) ", line)]
    return [shlex.split(c) for c in spans + blocks if "..." not in c]


def program(argv):
    """What a command runs: the script for ``python SCRIPT``, else the executable (``./project run`` dropped)."""
    if argv[:2] == PROJECT_RUN:
        argv = argv[2:]
    return argv[1] if argv[0] == "python" else argv[0]


def commands_of(readme, name):
    return [c for c in documented_commands(readme) if program(c) == name]


def run_params(argv):
    """``{name: value}`` of the ``-p name:=value`` pairs of a node's command line."""
    return dict(argv[i + 1].split(":=", 1) for i, a in enumerate(argv) if a == "-p")


def redirected(arg, paths):
    """A ``name:=value`` argument with the value replaced by ``paths[name]`` if there is one."""
    name = arg.split(":=", 1)[0]
    return f"{name}:={paths[name]}" if ":=" in arg and name in paths else arg


def test_every_documented_command_has_a_short_form_here():
    found = {program(c) for readme in (BAGS_README, MODELS_README) for c in documented_commands(readme)}
    assert found == {RECORD, MAKE, *ROBOT}, "a README documents a command this test does not run: add its short form"
    assert len(commands_of(BAGS_README, RECORD)) == 3        # grid_good, grid_flipped, arena_a


def script(path):
    """The module of a documented script (``python SCRIPT`` runs its ``main``); imported once, from the repository."""
    spec = importlib.util.spec_from_file_location(Path(path).stem, ROOT / path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_fixture_recording_commands_build_their_graph(capsys):
    """Each ``record_fixture.py`` line of the table parses and builds the processes and parameters it would start."""
    record_fixture = script(RECORD)
    for argv in commands_of(BAGS_README, RECORD):
        assert record_fixture.main(argv[2:] + ["--dry-run"]) == 0, shlex.join(argv)
        out = capsys.readouterr().out
        started = dict(line.removeprefix("record_fixture: ").split(": ", 1) for line in out.splitlines())
        if "--domain" in argv:                                # the arena: the recorder beside irldc-session
            assert set(started) == {"recorder", "irldc-session"}
            assert f"--domain {argv[argv.index('--domain') + 1]}" in started["irldc-session"]
        else:
            assert set(started) == {"recorder", "learner", "reward_estimator", "simulated_teacher"}
            teacher = run_params(shlex.split(started["simulated_teacher"]))
            assert teacher["critique_budget"] == argv[argv.index("--budget") + 1]
        assert started["recorder"].split()[2] == argv[2]      # -o OUT


def test_the_derive_command_writes_the_checked_in_bags(tmp_path, capsys):
    (argv,) = commands_of(BAGS_README, MAKE)
    assert script(MAKE).main(argv[2:] + ["--out", str(tmp_path)]) == 0
    derived = re.findall(r"^\| `(\w+)/` \|", BAGS_README.read_text().split("## Derived from")[1], re.M)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(derived)
    for name in derived:
        for made in (tmp_path / name).iterdir():
            assert made.read_bytes() == (ROOT / "test" / "bags" / name / made.name).read_bytes(), made


@pytest.mark.ros
def test_the_model_collection_commands_start_and_take_every_documented_parameter(ros_domain, tmp_path):
    from rcl_interfaces.srv import ListParameters

    import rclpy
    from irldc_core.domains.arena import ArenaWorld, load_transition_model
    from irldc_ros.packages import executable
    from irldc_ros.session_robot import ROBOT_PACKAGES

    argvs = {program(c): c[len(PROJECT_RUN):] for c in documented_commands(MODELS_README)}
    assert set(argvs) == set(ROBOT)
    # The shipped files stay as they are: the collector writes its log and model here.
    moved = {"log": tmp_path / "triplets.csv", "model": tmp_path / "model.npz"}
    procs = {}
    for name in ROBOT:
        argv = [str(executable(name, ROBOT_PACKAGES[name]))] + [redirected(a, moved) for a in argvs[name][1:]]
        procs[name] = subprocess.Popen(argv, stdout=open(tmp_path / f"{name}.log", "w"), stderr=subprocess.STDOUT)
    rclpy.init()
    node = rclpy.create_node("documented_commands_probe")
    try:
        for name in ROBOT:                  # each is up once it answers: built with its parameters
            client = node.create_client(ListParameters, f"/{name}/list_parameters")
            deadline = time.monotonic() + RUN_TIMEOUT
            while not client.wait_for_service(timeout_sec=0.5):
                dead = {n: p.returncode for n, p in procs.items() if p.poll() is not None}
                assert not dead, f"exited: {dead}; logs in {tmp_path}"
                assert time.monotonic() < deadline, f"{name} not up in {RUN_TIMEOUT:.0f} s; logs in {tmp_path}"
            future = client.call_async(ListParameters.Request())
            rclpy.spin_until_future_complete(node, future, timeout_sec=10)
            unknown = set(run_params(argvs[name])) - set(future.result().result.names)
            assert not unknown, f"{name} has no parameter {', '.join(sorted(unknown))}"
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        for proc in procs.values():
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
        codes = {}
        for name, proc in procs.items():
            try:
                codes[name] = proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                proc.send_signal(signal.SIGUSR1)            # its threads' stacks into its log (node_main)
                time.sleep(1.0)
                proc.kill()
                codes[name] = proc.wait()
    assert codes == {name: 0 for name in ROBOT}, f"{codes}; " + " | ".join(
        f"{n}'s log ends: " + " / ".join((tmp_path / f"{n}.log").read_text(errors="replace").splitlines()[-15:])
        for n, c in codes.items() if c != 0)
    load_transition_model(moved["model"], ArenaWorld("arena_a"))       # Ctrl-C: the model of what it logged


def test_project_run_runs_the_command_where_it_is_called_from(tmp_path):
    """``./project run CMD`` sets up in the checkout but runs CMD in the caller's directory, so a user's
    relative paths (``irldc-replay bags/monday``, ``--out out/x``) are theirs, not the checkout's."""
    (tmp_path / "mine.txt").write_text("here")
    result = subprocess.run([str(ROOT / "project"), "run", "python", "-c",
                             "import os; print(os.getcwd()); print(open('mine.txt').read())"],
                            cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr
    assert result.stdout.split() == [str(tmp_path), "here"]
