"""``irldc-highway`` driven by keys through a real pseudo-terminal, as a person would drive it."""

import json
import subprocess
import termios

import numpy as np
import pytest

from irldc_core.domains.highway import LEFT, NO_OP, RIGHT, SLOW_DOWN, SPEED_UP, HighwayWorld

from highway_terminal import _find_program

ARROW_LEFT, ARROW_UP, ARROW_RIGHT, ARROW_DOWN = "\x1b[D", "\x1b[A", "\x1b[C", "\x1b[B"


@pytest.fixture(scope="module")
def world():
    return HighwayWorld()


def start(terminal, tmp_path, *extra):
    out = tmp_path / "session.json"
    term = terminal(["--out", str(out), "--pace", "0", "--no-colour", "--seed", "3", *extra])
    term.read_until("you drive:")
    return term, out


def is_successor(world, s, a, s_next):
    row = s * world.n_actions + a
    P = world.mdp.P
    return s_next in P.indices[P.indptr[row]:P.indptr[row + 1]]


def test_driving_keys_become_demonstrations_in_order(terminal, tmp_path, world):
    term, out = start(terminal, tmp_path)
    for key in (ARROW_LEFT, "w", ARROW_RIGHT, "s", " ", "d", ARROW_DOWN, "a", ARROW_UP):
        term.send(key)
        term.read_until("you: ")
    term.send("q")
    assert term.wait() == 0
    record = json.loads(out.read_text())
    demos = np.array(record["demos"])
    assert demos[:, 1].tolist() == [LEFT, SPEED_UP, RIGHT, SLOW_DOWN, NO_OP, RIGHT, SLOW_DOWN, LEFT, SPEED_UP]
    assert all(is_successor(world, s, a, s2) for (s, a), (s2, _) in zip(demos[:-1], demos[1:]))
    assert record["critiques"] == [] and record["theta"] is None
    assert "saved 9 demonstrations and 0 critiques" in term.output


def test_good_and_bad_keys_critique_the_decision_on_screen(terminal, tmp_path, world):
    term, out = start(terminal, tmp_path)
    for key in ("w", ARROW_RIGHT, " "):
        term.send(key)
        term.read_until("you: ")
    term.send("l")
    term.read_until("decision 3:")
    screens = []
    for i, key in enumerate(("b", "g", " ", "b")):
        term.send(key)
        screens.append(term.read_until(f"decision {4 + i}:"))
    term.send("q")
    assert term.wait() == 0
    record = json.loads(out.read_text())
    critiques = np.array(record["critiques"])
    assert critiques[:, 2].tolist() == [-1, 1, -1]
    assert record["experience"] == critiques[:, :2].tolist()
    assert len(record["demos"]) == 3 and len(record["theta"]) == len(world.feature_names)
    assert "bad" in screens[0].split("decision 3:")[1] and "good" in screens[1].split("decision 4:")[1]


def test_the_learner_updates_its_reward_after_a_batch_of_decisions(terminal, tmp_path):
    term, out = start(terminal, tmp_path, "--batch", "2")
    term.send("l")
    term.read_until("decision 0:")
    for i, key in enumerate("bb"):
        term.send(key)
        term.read_until(f"decision {1 + i}:")
    assert term.read_until("critiques 2 (bad 2)   updates 2")
    term.send("q")
    assert term.wait() == 0
    assert json.loads(out.read_text())["updates"] == 2      # hand-over (θ from the demos) and one batch


def test_the_terminal_is_in_cbreak_mode_while_driving_and_restored_on_exit(terminal, tmp_path):
    term, _ = start(terminal, tmp_path)
    before = term.initial_attrs
    assert before[3] & termios.ICANON and before[3] & termios.ECHO
    during = term.attrs()
    assert not during[3] & termios.ICANON and not during[3] & termios.ECHO
    term.send("q")
    assert term.wait() == 0
    assert term.attrs() == before
    assert term.output.rstrip().endswith("session.json") and "\x1b[?25h" in term.output   # cursor shown again


def test_ctrl_c_saves_the_session_and_restores_the_terminal(terminal, tmp_path):
    term, out = start(terminal, tmp_path)
    term.send("w")
    term.read_until("you: ")
    term.send("\x03")
    assert term.wait() == 0
    assert term.attrs() == term.initial_attrs
    assert len(json.loads(out.read_text())["demos"]) == 1
    assert "interrupted; saved 1 demonstrations" in term.output and "Traceback" not in term.output


def test_without_a_terminal_it_says_so_and_exits_2(tmp_path):
    proc = subprocess.run([_find_program(), "--out", str(tmp_path / "s.json")], stdin=subprocess.DEVNULL,
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert "needs an interactive terminal" in proc.stderr and "Traceback" not in proc.stderr


def test_a_bad_domain_file_is_named_without_a_traceback(tmp_path, capsys):
    """Through the program's ``main(argv)`` in this process (the file is read before the terminal is looked at;
    test_without_a_terminal_it_says_so_and_exits_2 runs the installed program itself)."""
    from irldc_core.domains.highway_cli import main
    bad = tmp_path / "road.yaml"
    bad.write_text("name: road\nkind: highway\nwindow: 1\n")
    assert main(["--domain", str(bad)]) == 2
    err = capsys.readouterr().err
    assert str(bad) in err and "features: missing" in err and "Traceback" not in err


def test_an_unwritable_session_file_is_named_and_exits_1(terminal, tmp_path):
    term = terminal(["--out", str(tmp_path / "file" / "session.json"), "--log-dir", str(tmp_path / "logs"),
                     "--pace", "0", "--no-colour"])
    term.read_until("you drive:")
    (tmp_path / "file").write_text("")          # the record's folder cannot be made now
    term.send("q")
    assert term.wait() == 1
    assert term.attrs() == term.initial_attrs
    assert "cannot write the session" in term.output and "Traceback" not in term.output


def test_a_log_folder_it_cannot_make_is_one_line_before_the_terminal_is_taken(terminal, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    term = terminal(["--out", str(tmp_path / "session.json"), "--log-dir", str(blocker / "logs"), "--no-colour"])
    assert term.wait() == 2
    assert term.attrs() == term.initial_attrs
    assert f"irldc-highway: --log-dir: log_dir {blocker / 'logs'}: cannot be created" in term.output
    assert "Traceback" not in term.output and not (tmp_path / "session.json").exists()
