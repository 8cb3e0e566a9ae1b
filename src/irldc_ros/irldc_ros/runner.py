"""``main()`` for the nodes: init, construct, spin, stop cleanly, destroy, shutdown.

A configuration problem (a bad domain file, a parameter outside its choices)
prints one line naming it and exits with status 2, no traceback; any other
failure is one line and status 1 (:mod:`irldc_core.failures`, traceback with
``--verbose``). SIGINT and
SIGTERM end the spin with the context still valid, so a node's ``shutdown()``
hook can still publish (the learner and the keyboard teacher send a zero
``cmd_vel``) before the node is destroyed.
"""

from __future__ import annotations

import signal
import sys

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

from irldc_core import DomainError
from irldc_core.failures import command

from .bodies import DomainNotSupported, ModelFileError
from .params import ParameterError

CONFIG_ERRORS = (DomainError, DomainNotSupported, ModelFileError, ParameterError)


class Stop(Exception):
    """Raised in the main thread by SIGTERM."""


def _raise_stop(signum, frame):
    raise Stop(signal.Signals(signum).name)


def build_node(cls, prog, **kwargs):
    """Construct a node, or print a one-line configuration error and return None."""
    try:
        return cls(**kwargs)
    except CONFIG_ERRORS as exc:
        print(f"{prog}: {exc}", file=sys.stderr)
        return None


def run_node(cls, args=None):
    """Run a node to the end; any other failure is ``prog: problem`` and exit 1 (irldc_core.failures)."""
    return command(getattr(cls, "prog", cls.__name__.lower()))(_run_node)(args, cls)


def _run_node(args, cls):
    prog = cls.__name__.lower()
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    previous = signal.signal(signal.SIGTERM, _raise_stop)
    # Even when started with SIGINT ignored (a background job), stop cleanly when asked to.
    signal.signal(signal.SIGINT, signal.default_int_handler)
    node = None
    try:
        node = build_node(cls, getattr(cls, "prog", prog))
        if node is None:
            return 2
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        # spin_once with a timeout, not spin(): the wait must return now and then so that Python can
        # run the SIGINT/SIGTERM handlers even when no timer fires (use_sim_time with /clock stopped).
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.2)
    except (KeyboardInterrupt, Stop, ExternalShutdownException):
        pass
    finally:
        signal.signal(signal.SIGTERM, previous)
        if node is not None:
            hook = getattr(node, "shutdown", None)
            if hook is not None and rclpy.ok():
                hook()
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
