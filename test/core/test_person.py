"""The simulated person (irldc_core.person): reaction delays, slips and pauses on given times, no ROS."""

import math

import numpy as np
import pytest

from irldc_core.person import Answer, Person, PersonModel


def answers_to(person, n, *, every=1.0, value=1):
    """Hear ``n`` decisions ``every`` seconds apart (steps 0..n-1); the answer (or None) to each."""
    return [person.hear(step, value, step * every) for step in range(n)]


def test_without_delay_slip_or_pause_every_answer_is_given_at_once_unchanged_and_nothing_is_drawn():
    person = Person(PersonModel(), rng=7)
    streams = (person._pause_rng, person._delay_rng, person._slip_rng)
    before = [g.bit_generator.state for g in streams]
    assert person.hear(12, -1, 3.5) == Answer(12, -1, 3.5, False)
    assert person.due(3.5) == [Answer(12, -1, 3.5, False)] and person.pending == 0
    assert [g.bit_generator.state for g in streams] == before


def test_an_answer_is_due_its_delay_after_the_decision_was_heard_and_not_before():
    person = Person(PersonModel(reaction_time=0.4, reaction_spread=0.0))
    a = person.hear(5, 1, 10.0)
    assert a == Answer(5, 1, 10.4, False)
    assert person.due(10.39) == [] and person.next_due == 10.4
    assert person.due(10.4) == [a] and person.next_due is None


def test_answers_come_back_earliest_first_whatever_order_they_were_heard_in():
    person = Person(PersonModel(reaction_time=0.5, reaction_spread=1.0), rng=3)
    heard = answers_to(person, 20, every=0.1)
    given = person.due(math.inf)
    assert [a.due for a in given] == sorted(a.due for a in heard)
    assert sorted(a.step for a in given) == list(range(20))


def test_delays_are_log_normal_with_the_given_median_so_some_land_after_twice_the_median():
    person = Person(PersonModel(reaction_time=0.15, reaction_spread=0.5), rng=0)
    delays = np.array([a.due - a.step for a in answers_to(person, 4000)])
    assert np.median(delays) == pytest.approx(0.15, rel=0.05)
    assert np.std(np.log(delays)) == pytest.approx(0.5, rel=0.05)
    # P(delay > 2 × median) = P(z > ln 2 / σ) = 8.3 % for σ = 0.5: answers after a window of twice the median
    assert np.mean(delays > 0.3) == pytest.approx(0.083, abs=0.015)


def test_a_slip_flips_the_value_with_its_probability_and_says_so():
    person = Person(PersonModel(slip=0.1), rng=1)
    answers = answers_to(person, 5000, value=-1)
    slipped = np.array([a.slipped for a in answers])
    assert all(a.value == (1 if a.slipped else -1) for a in answers)
    assert slipped.mean() == pytest.approx(0.1, abs=0.015) and person.slips == slipped.sum()


def test_the_same_seed_slips_on_the_same_decisions_whatever_the_reaction_time():
    """Each kind of draw has its own stream: a reaction time changes when the answers come, not which slip."""
    at_once = [a.slipped for a in answers_to(Person(PersonModel(slip=0.2), rng=5), 300)]
    slow = [a.slipped for a in answers_to(Person(PersonModel(slip=0.2, reaction_time=0.4), rng=5), 300)]
    assert at_once == slow and any(at_once)


def test_without_slip_no_value_is_ever_flipped():
    person = Person(PersonModel(reaction_time=0.2), rng=1)
    assert all(a.value == 1 and not a.slipped for a in answers_to(person, 500))


def test_a_pause_leaves_every_decision_in_it_unanswered_and_answers_resume_after_it():
    person = Person(PersonModel(pause_probability=0.05, pause_seconds=5.0), rng=2)
    until = -math.inf
    for step in range(2000):
        now = 0.5 * step
        in_pause = now < until
        a = person.hear(step, 1, now)
        if in_pause:
            assert a is None                                  # nothing is answered in a pause
        elif a is None:
            assert person.paused_until >= now                 # this decision started one
            until = person.paused_until
        else:
            assert a.due == now
    assert person.pauses > 20 and 0 < person.unanswered < 2000 - 1000
    # about 5 % of the decisions outside a pause start one of mean 5 s (10 decisions): ~1/3 go unanswered
    assert person.unanswered / 2000 == pytest.approx(0.05 * 11 / (1 + 0.05 * 10), abs=0.08)


def test_the_same_seed_gives_the_same_answers():
    model = PersonModel(reaction_time=0.3, slip=0.2, pause_probability=0.1, pause_seconds=2.0)
    assert answers_to(Person(model, rng=42), 300) == answers_to(Person(model, rng=42), 300)


def test_forgetting_drops_the_answers_not_yet_given():
    person = Person(PersonModel(reaction_time=1.0, reaction_spread=0.0))
    answers_to(person, 3, every=0.1)
    assert person.forget() == 3 and person.due(math.inf) == [] and person.pending == 0


@pytest.mark.parametrize("settings, problem", [
    ({"reaction_time": -0.1}, "reaction_time: must be 0 or more seconds, got -0.1"),
    ({"reaction_time": math.nan}, "reaction_time: must be 0 or more seconds, got nan"),
    ({"reaction_spread": -1.0}, "reaction_spread: must be 0 or more"),
    ({"slip": 1.0}, "slip: must be a probability in [0, 1), got 1.0"),
    ({"slip": -0.01}, "slip: must be a probability in [0, 1)"),
    ({"pause_probability": 1.5}, "pause_probability: must be a probability in [0, 1]"),
    ({"pause_seconds": math.inf}, "pause_seconds: must be 0 or more seconds"),
])
def test_settings_a_person_cannot_have_are_refused_naming_the_field(settings, problem):
    with pytest.raises(ValueError) as err:
        PersonModel(**settings)
    assert str(err.value).startswith(problem)
