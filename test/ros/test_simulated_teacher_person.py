"""The simulated teacher node as a person's adapter (issue 28): it hands each decision to irldc_core.person and
publishes the answers when due, on its own clock. Driven by calling its callbacks, no other node: the messages it
would publish are caught where it publishes them."""

import time

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter

from irldc_ros import messages as m

pytestmark = [pytest.mark.ros]


@pytest.fixture
def teacher(ros_domain):
    """``make(**parameters)``: a SimulatedTeacherNode in learn mode on the grid whose critiques and modes are
    caught in ``node.sent``, a list of ``("critique", Critique)`` / ``("mode", mode)``."""
    from irldc_ros.simulated_teacher import SimulatedTeacherNode

    context = rclpy.Context()
    rclpy.init(context=context)
    made = []

    def make(**params):
        params = {"demo_steps": 0, "seed": 3, **params}
        node = SimulatedTeacherNode(context=context,
                                    parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])
        node.sent = []
        node.pub_critique.publish = lambda msg: node.sent.append(("critique", m.unpack_critique(msg)))
        node.pub_mode.publish = lambda msg: node.sent.append(("mode", m.unpack_mode(msg)))
        node.stage = m.LEARN
        made.append(node)
        return node

    yield make
    for node in made:
        node.destroy_node()
    rclpy.shutdown(context=context)


def decide(node, step, state=0, action=3):
    node.on_decision(m.pack_decision(m.Decision(step, state, action)))


def critiques(node):
    return [c for kind, c in node.sent if kind == "critique"]


def spin_for(node, seconds):
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.01)
    executor.remove_node(node)


def test_without_a_reaction_time_the_critique_goes_out_in_the_decisions_own_callback(teacher):
    node = teacher()
    decide(node, 7)
    (c,) = critiques(node)
    assert c.step == 7 and c.value in (m.GOOD, m.BAD)


def test_with_a_reaction_time_the_critique_goes_out_that_long_after_the_decision_naming_its_step(teacher):
    node = teacher(reaction_time=0.3, reaction_spread=0.0)
    decide(node, 7)
    decided = time.monotonic()
    assert critiques(node) == []                            # not at once
    while not critiques(node) and time.monotonic() - decided < 5.0:
        spin_for(node, 0.02)
    assert critiques(node)[0].step == 7
    assert 0.25 <= time.monotonic() - decided < 1.5         # its timer, on the node's clock


def test_slips_flip_the_critique_the_teacher_meant(teacher):
    honest, slipping = teacher(), teacher(slip=0.5)
    for step in range(200):
        decide(honest, step, state=step % 100, action=step % 5)
        decide(slipping, step, state=step % 100, action=step % 5)
    flipped = sum(a.value != b.value for a, b in zip(critiques(honest), critiques(slipping)))
    assert 60 < flipped < 140 and slipping.person.slips == flipped


def test_the_budget_ends_once_the_last_critiques_record_is_back_not_before(teacher):
    node = teacher(critique_budget=2)
    decide(node, 0)
    decide(node, 1)
    decide(node, 2)                                         # over the budget: not answered
    assert [c.step for c in critiques(node)] == [0, 1] and ("mode", m.SATISFIED) not in node.sent
    node.on_experience(m.pack_experience(m.Experience(1, 0, 3, 1, critiques(node)[1].value, m.OWN)))
    assert node.sent[-1] == ("mode", m.SATISFIED)


def test_a_person_out_of_range_is_refused_naming_the_parameter(teacher):
    from irldc_ros_base.params import ParameterError
    with pytest.raises(ParameterError) as err:
        teacher(slip=1.0)
    assert str(err.value) == "parameter slip: must be a probability in [0, 1), got 1.0"
