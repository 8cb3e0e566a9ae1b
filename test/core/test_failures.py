"""The one rule for command-line failures (irldc_core.failures): ``prog: problem``, exit 1, traceback with --verbose."""

import subprocess
import sys

import pytest

from irldc_core.failures import command, strip_verbose

PROGRAM = """
import sys
from irldc_core.failures import command

@command("demo")
def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    assert "--verbose" not in argv, argv          # the flag never reaches a parser that does not take it
    kind = argv[0]
    if kind == "type":
        return {}["x"] + 1
    if kind == "recursion":
        def f(n): return f(n + 1)
        return f(0)
    if kind == "os":
        open("/no/such/file")
    if kind == "value":
        raise ValueError("a bad value\\nover two lines")
    if kind == "interrupt":
        raise KeyboardInterrupt
    if kind == "usage":
        sys.exit(2)
    return 0

sys.exit(main())
"""


def run(*args, env=None):
    return subprocess.run([sys.executable, "-c", PROGRAM, *args], capture_output=True, text=True, timeout=60,
                          env=env)


@pytest.mark.parametrize("kind, line", [
    ("type", "demo: KeyError: 'x'"),
    ("recursion", "demo: input nested too deeply"),
    ("os", "demo: /no/such/file: No such file or directory"),
    ("value", "demo: a bad value over two lines"),
])
def test_a_failure_is_one_line_and_exit_1(kind, line):
    proc = run(kind)
    assert proc.returncode == 1 and proc.stderr.splitlines() == [line]


def test_verbose_adds_the_traceback_from_the_flag_or_the_environment():
    import os
    proc = run("type", "--verbose")
    assert proc.returncode == 1 and "Traceback" in proc.stderr and proc.stderr.splitlines()[-1] == "demo: KeyError: 'x'"
    proc = run("type", env=dict(os.environ, IRLDC_VERBOSE="1"))
    assert "Traceback" in proc.stderr


def test_interrupt_and_usage_errors_keep_their_status():
    assert run("interrupt").returncode == 130 and run("interrupt").stderr.strip() == "demo: interrupted"
    assert run("usage").returncode == 2 and run("ok").returncode == 0


def test_verbose_is_stripped_outside_ros_args_only():
    assert strip_verbose(["a", "--verbose", "--ros-args", "--verbose", "--", "--verbose"]) == \
        ["a", "--ros-args", "--verbose", "--"]


def test_a_program_with_its_own_verbose_sees_it(monkeypatch):
    monkeypatch.setenv("IRLDC_VERBOSE", "")         # the flag sets it: restored after the test
    seen = []

    @command("own", own_verbose=True)
    def main(argv=None):
        seen.append(argv)
        return 0

    assert main(["--verbose"]) == 0 and seen == [["--verbose"]]
