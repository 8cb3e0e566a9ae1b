"""``main()`` for the nodes: init, build, spin, stop cleanly, destroy, shutdown.

A configuration problem while the node is built (any
:class:`irldc_core.failures.ConfigError`: a bad domain or model file, a
parameter outside its range or choices) prints one line naming it and exits
with status 2, no traceback; any other failure is one line and status 1
(:mod:`irldc_core.failures`, traceback with ``--verbose``). SIGINT and SIGTERM
end the spin with the context still valid (rclpy's own handler shuts the
context down under a running take, which ends in a traceback); an interrupt that
rclpy's C++ turns into another error on its way out is still the stop (exit 0).

What a node class may define for :func:`run_node`:

- ``prog``: its name in error lines (default: the class name in lower case);
- ``finished``: an attribute that turns true when the node's work is done (the
  spin ends, exit 0);
- ``shutdown()``: called at the end while the context is still valid, so it can
  still publish (the learner and the keyboard teacher send a zero ``cmd_vel``);
- ``close()``: called at the end in every case, after ``shutdown()`` and before the
  node is destroyed (a simulation disconnects, a collector writes its model).

:class:`BackgroundSpin` spins an executor in a thread for a program that does its own work
in the main thread (``irldc-session``, ``teleop_key``) and stops it without rclpy's race at
shutdown.
"""

from __future__ import annotations

import signal
import sys
import threading
import time

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

from irldc_core.failures import CONFIG_ERROR_STATUS, ConfigError, command

from . import params_files
from .clock_guard import guard_sim_time


class BackgroundSpin:
    """Spin ``executor`` in a daemon thread from :meth:`start` until :meth:`stop`.

    rclpy's (Jazzy) ``Executor.shutdown`` does not wait for the callbacks that are running (its
    wait is skipped once the shutdown flag is set) and destroys the executor's guard condition
    under them, and a ``MultiThreadedExecutor`` never joins its worker threads. A callback still
    queued behind a busy one then triggers the destroyed guard, and at exit rclpy prints "The
    following exception was never retrieved: cannot use Destroyable because destruction was
    requested" (seen after 1 in 2 grid sessions of ``irldc-session``). :meth:`stop` ends the spin
    loop first, then waits (up to ``timeout``) for the callbacks already handed to the worker
    threads, and only then shuts the executor down.

    A callback that raises ends the spin. With ``keep_failure`` the exception is kept in :attr:`failure` (no
    traceback from the thread) for the main thread to raise with :meth:`check`, so a node failing in a program
    that spins it here is that program's one-line failure, never a thread dying while the program waits.
    """

    def __init__(self, executor, period=0.1, *, keep_failure=False):
        self.executor, self.period, self.keep_failure = executor, float(period), keep_failure
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True, name="spin")
        self.failure = None

    def start(self):
        self._thread.start()
        return self

    def _spin(self):
        try:
            while not self._stop.is_set() and self.executor.context.ok():
                self.executor.spin_once(timeout_sec=self.period)
        except ExternalShutdownException:
            pass
        except Exception as exc:        # noqa: BLE001 — a node's callback failed: the main thread says so
            if not self.keep_failure:
                raise
            self.failure = exc

    def check(self):
        """Raise the exception a callback ended the spin with (if one did)."""
        if self.failure is not None:
            raise self.failure

    def stop(self, timeout=2.0) -> bool:
        """Stop spinning and shut the executor down; False when a callback outlived ``timeout`` s."""
        deadline = time.monotonic() + float(timeout)
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout)
        # MultiThreadedExecutor keeps the handlers it gave its workers in ``_futures`` (no public view).
        running = [f for f in list(getattr(self.executor, "_futures", ())) if not f.done()]
        while running and time.monotonic() < deadline:
            time.sleep(0.01)
            running = [f for f in running if not f.done()]
        self.executor.shutdown(timeout_sec=max(0.0, deadline - time.monotonic()))
        return not running and not self._thread.is_alive()


class Stop(Exception):
    """Raised in the main thread by SIGTERM (:func:`raise_stop`)."""


def raise_stop(signum, frame):
    """A signal handler: raise :class:`Stop` (``signal.signal(signal.SIGTERM, raise_stop)``)."""
    raise Stop(signal.Signals(signum).name)


def build_node(cls, prog, **kwargs):
    """Construct a node, or print a one-line configuration error and return None."""
    try:
        return cls(**kwargs)
    except ConfigError as exc:
        print(f"{prog}: {exc}", file=sys.stderr)
        return None


def node_prog(cls):
    """A node class's name in error lines."""
    return getattr(cls, "prog", cls.__name__.lower())


def run_node(cls, args=None):
    """Run a node to the end; its exit status (0, 2 for a configuration error, 1 for any other failure)."""
    return command(node_prog(cls))(_run_node)(args, cls)


def _run_node(args, cls):
    files = params_files.files_in(sys.argv if args is None else args)
    try:
        for path in files:                # before rcl reads them: one line, not rcl's two and exit 1
            params_files.load(path)
    except params_files.ParamsFileError as exc:
        print(f"{node_prog(cls)}: {exc}", file=sys.stderr)
        return CONFIG_ERROR_STATUS
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stopping = []                     # the stop signals received

    def on_signal(signum, frame):
        stopping.append(signum)
        if signum == signal.SIGINT:
            raise KeyboardInterrupt
        raise_stop(signum, frame)

    previous = signal.signal(signal.SIGTERM, on_signal)
    # Even when started with SIGINT ignored (a background job), stop cleanly when asked to.
    signal.signal(signal.SIGINT, on_signal)
    node = None
    try:
        node = build_node(cls, node_prog(cls))
        if node is None:
            return CONFIG_ERROR_STATUS
        try:
            params_files.check_node(node, files)
        except params_files.ParamsFileError as exc:
            print(f"{node_prog(cls)}: {exc}", file=sys.stderr)
            return CONFIG_ERROR_STATUS
        diag = getattr(node, "diag", None)
        for key, near in params_files.unknown_command_line_parameters(node, sys.argv if args is None else args):
            node.get_logger().warning(f"-p {key}: {node.get_name()} has no such parameter; ignored"
                                      + (f" (did you mean {near!r}?)" if near else ""))
            if diag:
                diag.count("unknown parameters ignored")
        guard_sim_time(node, diag.count if diag else (lambda key, n=1: None), publish=diag.publish if diag else None)
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        # spin_once with a timeout, not spin(): the wait must return now and then so that Python can
        # run the SIGINT/SIGTERM handlers even when no timer fires (use_sim_time with /clock stopped).
        while rclpy.ok() and not getattr(node, "finished", False):
            executor.spin_once(timeout_sec=0.2)
    except (KeyboardInterrupt, Stop, ExternalShutdownException):
        pass
    except Exception:
        # The interrupt raised inside a call into rclpy's C++ (taking a message) comes out as that call's
        # error ("RuntimeError: Unable to convert call argument ..."): asked to stop, it is the stop.
        if not stopping:
            raise
    finally:
        signal.signal(signal.SIGTERM, previous)
        if node is not None:
            _end(node)
        rclpy.try_shutdown()
    return 0


def _end(node):
    try:
        hook = getattr(node, "shutdown", None)
        if hook is not None and rclpy.ok():
            hook()
    finally:
        try:
            close = getattr(node, "close", None)
            if close is not None:
                close()
        finally:
            node.destroy_node()
