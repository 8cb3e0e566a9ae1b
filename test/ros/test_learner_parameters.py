"""The learner's run-time parameters reach its acting loop when they are set, not by polling every tick."""

import pytest
import rclpy
from rclpy.parameter import Parameter

pytestmark = pytest.mark.ros


def test_a_parameter_set_at_run_time_reaches_the_acting_loop(ros_domain):
    from irldc_ros.learner import Learner

    context = rclpy.Context()
    rclpy.init(context=context)
    node = Learner(context=context, parameter_overrides=[Parameter("critique_window", value=2.0)])
    try:
        assert node.loop.settings.critique_window == 2.0
        result = node.set_parameters([Parameter("critique_window", value=3.5), Parameter("step_period", value=0.25)])
        assert all(r.successful for r in result)
        assert node.loop.settings.critique_window == 3.5 and node.loop.settings.step_period == 0.25
        refused = node.set_parameters([Parameter("exploration", value="sideways")])[0]
        assert not refused.successful and node.loop.settings.exploration == "probabilistic"
        assert node.query_sub is None
        node.set_parameters([Parameter("exploration", value="active")])
        assert node.loop.settings.exploration == "active" and node.query_sub is not None   # irldc/query read now
    finally:
        node.destroy_node()
        rclpy.shutdown(context=context)
