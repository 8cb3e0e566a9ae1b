"""One rule for how a command-line program fails: ``prog: problem``, a non-zero exit, no traceback.

Every command-line program of the workspace (``irldc-teach``, ``irldc-experiment``,
``irldc-highway``, ``irldc-replay``, ``irldc-session``, ``player``, ``recorder``, the
nodes through ``irldc_ros_base.node_main``, ``collect_transitions``) runs its ``main``
through :func:`command`. A configuration the program cannot run with is a
:class:`ConfigError` (a domain or model file, a parameter): one line naming it and exit
status :data:`CONFIG_ERROR_STATUS` (2). The program still reports the problems it
expects in its own words; whatever escapes it becomes one line on stderr,

    prog: <what went wrong>

and exit status 1 (130 on Ctrl-C). ``--verbose`` on the command line, or
``IRLDC_VERBOSE=1`` in the environment, prints the traceback as well (the flag sets the
variable, so the processes a program starts show theirs too).
"""

from __future__ import annotations

import faulthandler
import functools
import os
import signal
import sys
import traceback
from typing import Optional

VERBOSE_FLAG = "--verbose"
FAILED, INTERRUPTED = 1, 130
CONFIG_ERROR_STATUS = 2
MAX_PROBLEM_CHARS = 400


class ConfigError(ValueError):
    """A configuration the program cannot run with; the message names the file, field or parameter.

    The base of ``DomainError``, ``ParameterError``, ``ModelFileError`` and ``DomainNotSupported``:
    a program that catches it says the message in one line and exits with :data:`CONFIG_ERROR_STATUS`.
    """


def argument_in_range(kind, low, high, what):
    """An argparse ``type``: the text as ``kind`` in ``low..high``, else argparse's one line saying why
    not (``what``: what the value must be) and exit 2, before the program does anything."""
    import argparse

    def parse(text):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not {what}") from None
        if not low <= value <= high:            # NaN fails the comparison
            raise argparse.ArgumentTypeError(f"{text!r} is outside {low:g}..{high:g} ({what})")
        return value
    return parse


def replaces_other_run(path, what, ours) -> Optional[str]:
    """Why writing the results file ``path`` (``what`` it is, "a run.json") would replace those of a run made with
    settings other than ``ours`` (a dict of the keys it records), or None: the same settings again are a re-run,
    which replaces its own. For an ``--out`` (irldc-teach, irldc-experiment)."""
    import json

    if not os.path.exists(path):
        return None
    try:
        with open(path, encoding="utf-8") as f:
            earlier = json.load(f)
        # a key an older run did not record: it was made with that setting's earlier meaning, another one
        settings = {key: earlier.get(key, "(not recorded)") for key in ours}
    except (OSError, ValueError, AttributeError, TypeError):
        return f"--out: {path} exists and is not {what} this program wrote; choose another --out"
    differ = [key for key in ours if settings[key] != ours[key]]
    if differ:
        return (f"--out: {path} holds a run with other settings ({', '.join(f'{k} {settings[k]}' for k in differ)}); "
                "this run would replace it: choose another --out")
    return None


def write_failed(path, exc: OSError, doing="cannot write", after="") -> OSError:
    """The one line for a file that could not be written (a full disk, a folder gone, no permission): an
    ``OSError`` whose :func:`problem` is ``path: doing: <strerror> (<ERRNO>)`` and ``after`` (what became of
    what was written before). Raise it where the write failed, so the line names the file."""
    name = errno_name(exc.errno)
    why = exc.strerror or str(exc) or type(exc).__name__
    return OSError(exc.errno, f"{doing}: {why}" + (f" ({name})" if name else "") + (f"; {after}" if after else ""),
                   str(path))


def errno_name(number) -> str:
    """``ENOSPC`` for 28; "" for no errno."""
    import errno
    return errno.errorcode.get(number, "") if isinstance(number, int) else ""


def verbose_requested(argv=None) -> bool:
    """``--verbose`` among the arguments (``sys.argv`` by default) or ``IRLDC_VERBOSE`` set to a true value."""
    argv = sys.argv[1:] if argv is None else argv
    return VERBOSE_FLAG in list(argv) or os.environ.get("IRLDC_VERBOSE", "").lower() not in ("", "0", "false", "no")


def problem(exc: BaseException) -> str:
    """A failure in one line, in words: ``str(exc)`` where it says something, else its kind."""
    if isinstance(exc, RecursionError):
        return "input nested too deeply"
    if isinstance(exc, MemoryError):
        return "out of memory"
    if isinstance(exc, OSError) and exc.strerror:
        where = f"{exc.filename}: " if exc.filename else ""
        return f"{where}{exc.strerror}"
    text = " ".join(str(exc).split())
    if not text:
        return type(exc).__name__
    if len(text) > MAX_PROBLEM_CHARS:
        text = text[:MAX_PROBLEM_CHARS] + "…"
    return text if isinstance(exc, ValueError) else f"{type(exc).__name__}: {text}"


def report(prog: str, exc: BaseException, verbose: bool = False) -> int:
    """Print the one line (and with ``verbose`` the traceback first); the exit status."""
    if isinstance(exc, KeyboardInterrupt):
        print(f"{prog}: interrupted", file=sys.stderr)
        return INTERRUPTED
    if verbose:
        traceback.print_exception(type(exc), exc, exc.__traceback__, file=sys.stderr)
    print(f"{prog}: {problem(exc)}", file=sys.stderr)
    return FAILED


def strip_verbose(argv):
    """``argv`` without ``--verbose`` (outside ``--ros-args``), for programs whose parser does not take it."""
    out, inside = [], False
    for arg in argv:
        if arg == "--ros-args":
            inside = True
        elif inside and arg == "--":
            inside = False
        if inside or arg != VERBOSE_FLAG:
            out.append(arg)
    return out


def command(prog: str, *, own_verbose=False):
    """Decorate ``main(argv=None)``: failures become ``prog: problem`` and exit status 1.

    ``own_verbose``: the program's parser takes ``--verbose`` itself; otherwise the flag is
    removed from the arguments before ``main`` sees them (``sys.argv`` when ``argv`` is None).
    """
    def wrap(main):
        @functools.wraps(main)
        def run(argv=None, *args, **kwargs):
            verbose = verbose_requested(sys.argv[1:] if argv is None else argv)
            if verbose:                         # inner programs and child processes see it too
                os.environ["IRLDC_VERBOSE"] = "1"
            if not own_verbose:
                if argv is None:
                    sys.argv[:] = strip_verbose(sys.argv)
                else:
                    argv = strip_verbose(list(argv))
            try:        # SIGUSR1 prints every thread's stack to stderr: what a program that hangs is doing
                faulthandler.register(signal.SIGUSR1, all_threads=True)
            except (ValueError, RuntimeError, OSError):
                pass
            try:
                return main(argv, *args, **kwargs)
            except SystemExit:
                raise
            except BrokenPipeError:             # `prog | head`: stop quietly
                try:
                    os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
                except OSError:
                    pass
                return 0
            except BaseException as exc:        # noqa: BLE001 — the one place every failure ends up
                if isinstance(exc, GeneratorExit):
                    raise
                return report(prog, exc, verbose)
        return run
    return wrap
