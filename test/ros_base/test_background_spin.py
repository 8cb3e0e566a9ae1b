"""irldc_ros_base.node_main.BackgroundSpin: a spin thread that stops without rclpy's shutdown race."""

import threading
import time

import pytest

rclpy = pytest.importorskip("rclpy")


# an exception in the spin thread (rclpy's race) fails the test instead of becoming a warning
@pytest.mark.filterwarnings("error::pytest.PytestUnhandledThreadExceptionWarning")
@pytest.mark.parametrize("kind", ["single", "multi"])
def test_stopping_waits_for_running_callbacks_and_leaves_no_unretrieved_error(kind, capfd, ros_domain):
    """Six slow timers, each in its own group, on two worker threads: handlers wait in the pool's
    queue when the spin is stopped. With rclpy's own ``executor.shutdown()`` under a thread running
    ``executor.spin`` they start after the guard condition is destroyed and trigger it ("The
    following exception was never retrieved: cannot use Destroyable ...", 3 runs in 3 here, or an
    exception in the spin thread). Stopped by BackgroundSpin, the queued callbacks end first,
    nothing runs after the stop, and nothing is printed; three rounds, as the race is timing's."""
    from rclpy.context import Context

    for _ in range(3):
        context = Context()
        rclpy.init(context=context)
        try:
            one_round(context, kind)
        finally:
            rclpy.try_shutdown(context=context)
    err = capfd.readouterr().err
    assert "Destroyable" not in err and "never retrieved" not in err, err


def one_round(context, kind):
    import gc

    from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
    from rclpy.executors import MultiThreadedExecutor, SingleThreadedExecutor
    from rclpy.node import Node

    from irldc_ros_base.node_main import BackgroundSpin

    node = Node("spin_probe", context=context)
    executor = (SingleThreadedExecutor(context=context) if kind == "single"
                else MultiThreadedExecutor(num_threads=2, context=context))
    executor.add_node(node)
    busy, calls = threading.Event(), []

    def slow():
        busy.set()
        calls.append(time.monotonic())
        time.sleep(0.3)

    for _ in range(6):
        node.create_timer(0.01, slow, callback_group=MutuallyExclusiveCallbackGroup())
    spin = BackgroundSpin(executor).start()
    assert busy.wait(5.0)
    assert spin.stop(timeout=5.0)                       # the running callback ended within the timeout
    n = len(calls)
    time.sleep(0.2)
    assert len(calls) == n                              # nothing runs after the stop
    node.destroy_node()
    del executor, spin
    gc.collect()
