"""Declaring node parameters with descriptions, ranges and choices.

``declare(node, name, default, description, ...)`` declares one parameter with a
``ParameterDescriptor`` (description, numeric range, read-only flag, the allowed
choices in ``additional_constraints``) and returns its value; a value outside
the range or the choices, or of the wrong type, raises :class:`ParameterError`
naming the parameter. Values come from ``--params-file config/<node>.yaml``,
``-p name:=value`` or in-process overrides, in the usual ROS 2 order.
"""

from __future__ import annotations

from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException

from irldc_core.failures import ConfigError
from irldc_core.limits import MAX_SECONDS  # noqa: F401 (the learner's critique_window and step_period)

# Ranges that a node declares and that irldc-session checks on the flags setting them before any node starts:
# said once, here.
MAX_BUDGET = 10 ** 7                    # simulated_teacher critique_budget
MIN_SATISFIED, MAX_SATISFIED = -1e9, 2.0  # simulated_teacher satisfied_score (above 1: never satisfied)
MAX_DEMO_STEPS = 100000                 # simulated_teacher demo_steps
MAX_COLLECT = 10 ** 7                   # collect_transitions actions


class ParameterError(ConfigError):
    """A parameter value the node cannot run with (the message names the parameter)."""


def declare(node, name, default, description, *, lo=None, hi=None, choices=None, read_only=False):
    """Declare ``name`` with its descriptor; return its value (range and choices checked)."""
    desc = ParameterDescriptor(description=description, read_only=read_only)
    if lo is not None or hi is not None:
        if isinstance(default, bool) or not isinstance(default, (int, float)):
            raise TypeError(f"{name}: a range needs a numeric default")
        if isinstance(default, int):
            desc.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=1)]
        else:
            desc.floating_point_range = [FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)]
    if choices:
        desc.additional_constraints = "one of: " + ", ".join(choices)
    try:
        value = node.declare_parameter(name, default, desc).value
    except (InvalidParameterTypeException, InvalidParameterValueException) as exc:     # rclpy refused an override
        raise ParameterError(f"parameter {name}: {exc.args[0]}") from None
    if choices and value not in choices:
        raise ParameterError(f"parameter {name}: {value!r} is not one of {', '.join(choices)}")
    if lo is not None and not lo <= value <= hi:
        # rclpy checks ranges on set, not always on overrides: check here too.
        raise ParameterError(f"parameter {name}: {value!r} outside {lo}..{hi}")
    return value


def guard_choices(node, choices_by_name):
    """Refuse run-time ``ros2 param set`` values outside the choices."""

    def check(parameters):
        for p in parameters:
            allowed = choices_by_name.get(p.name)
            if allowed and p.value not in allowed:
                return SetParametersResult(successful=False,
                                           reason=f"{p.name}: {p.value!r} is not one of {', '.join(allowed)}")
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(check)


def declare_table(node, specs, read_only=False) -> dict:
    """Declare every parameter of a core table (``irldc_core.estimator.Parameter`` rows: name, default,
    description, range, choices) with its descriptor; ``{name: value}``."""
    return {spec.name: declare(node, spec.name, spec.default, spec.description, lo=spec.lo, hi=spec.hi,
                               choices=spec.choices or None, read_only=read_only) for spec in specs}
