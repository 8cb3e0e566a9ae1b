"""A severity chosen at run time (irldc_ros_base.log_levels): rclpy binds one to each call site."""

import pytest
from rclpy.logging import LoggingSeverity, get_logger

from irldc_ros_base.log_levels import log_at


def test_rclpy_refuses_a_second_severity_at_one_call_site_and_log_at_does_not():
    logger = get_logger("test_log_levels")
    logger.set_level(LoggingSeverity.DEBUG)      # every line enabled (rclpy checks the call site only then)

    def naive(level):
        getattr(logger, level)("a line")
    naive("info")
    with pytest.raises(ValueError, match="severity cannot be changed"):
        naive("warning")
    for level in ("info", "warning", "error", "debug", "info"):
        log_at(logger, level, f"a line at {level}")
