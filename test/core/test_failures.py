"""The one rule for command-line failures (irldc_core.failures): ``prog: problem``, exit 1, traceback with --verbose."""

import subprocess
import sys

import pytest

from irldc_core.failures import command, strip_verbose


@command("demo")
def demo(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    assert "--verbose" not in argv, argv          # the flag never reaches a parser that does not take it
    kind = argv[0]
    if kind == "type":
        return {}["x"] + 1
    if kind == "recursion":
        def f(n):
            return f(n + 1)
        return f(0)
    if kind == "os":
        open("/no/such/file")
    if kind == "value":
        raise ValueError("a bad value\nover two lines")
    if kind == "interrupt":
        raise KeyboardInterrupt
    if kind == "usage":
        sys.exit(2)
    return 0


@pytest.fixture(autouse=True)
def quiet(monkeypatch):
    monkeypatch.setenv("IRLDC_VERBOSE", "")         # --verbose sets it: restored after each test


@pytest.mark.parametrize("kind, line", [
    ("type", "demo: KeyError: 'x'"),
    ("recursion", "demo: input nested too deeply"),
    ("os", "demo: /no/such/file: No such file or directory"),
    ("value", "demo: a bad value over two lines"),
    ("interrupt", "demo: interrupted"),
])
def test_a_failure_is_one_line_and_a_non_zero_exit(capsys, kind, line):
    assert demo([kind]) == (130 if kind == "interrupt" else 1)
    assert capsys.readouterr().err.splitlines() == [line]


def test_verbose_adds_the_traceback_from_the_flag_or_the_environment(capsys, monkeypatch):
    assert demo(["type", "--verbose"]) == 1
    err = capsys.readouterr().err
    assert "Traceback" in err and err.splitlines()[-1] == "demo: KeyError: 'x'"
    monkeypatch.setenv("IRLDC_VERBOSE", "1")
    demo(["type"])
    assert "Traceback" in capsys.readouterr().err


def test_usage_errors_and_success_keep_their_status():
    with pytest.raises(SystemExit) as info:
        demo(["usage"])
    assert info.value.code == 2 and demo(["ok"]) == 0


def test_verbose_is_stripped_outside_ros_args_only():
    assert strip_verbose(["a", "--verbose", "--ros-args", "--verbose", "--", "--verbose"]) == \
        ["a", "--ros-args", "--verbose", "--"]


def test_a_program_with_its_own_verbose_sees_it():
    seen = []

    @command("own", own_verbose=True)
    def main(argv=None):
        seen.append(argv)
        return 0

    assert main(["--verbose"]) == 0 and seen == [["--verbose"]]


def test_a_real_program_exits_with_the_status_and_one_line():
    """One real process: what a shell sees (sys.argv, the exit status)."""
    program = ("import sys\nfrom irldc_core.failures import command\n"
               "@command('demo')\ndef main(argv=None):\n    assert '--verbose' not in sys.argv\n"
               "    raise TypeError('no')\nsys.exit(main())\n")
    proc = subprocess.run([sys.executable, "-c", program, "--verbose"], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 1 and proc.stderr.splitlines()[-1] == "demo: TypeError: no"
    assert "Traceback" in proc.stderr
