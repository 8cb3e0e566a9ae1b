"""What the teaching page may send teach_web (``parse_command``) and the keys it offers (``key_map``)."""

import json

import pytest

from irldc_ros import messages as m
from irldc_ros.teach_web import key_map, parse_command
from irldc_core.domains.registry import KINDS
from irldc_ros.teleop_key import CRITIQUE_KEYS, MODE_KEYS


def parse(obj, steps=(7,)):
    raw = obj if isinstance(obj, (str, bytes)) else json.dumps(obj)
    return parse_command(raw, 5, max_bytes=4096, known_steps=steps)


def test_a_critique_names_a_decision_the_page_was_shown_or_the_latest():
    assert parse({"type": "critique", "value": "good", "step": 7}) == {"type": "critique", "step": 7, "value": m.GOOD}
    assert parse({"type": "critique", "value": "bad"}) == {"type": "critique", "step": m.LATEST, "value": m.BAD}


def test_actions_and_modes_within_the_contract_are_accepted():
    assert parse({"type": "action", "action": 4}) == {"type": "action", "action": 4}
    assert parse({"type": "mode", "mode": "satisfied"}) == {"type": "mode", "mode": "satisfied"}


def test_an_answer_begun_within_a_reaction_time_of_a_new_decision_names_the_one_before():
    from irldc_core.teaching import REACTION
    steps = (6, 7)
    just = {"type": "critique", "value": "good", "step": 7, "shown_ms": 1000 * REACTION - 1}
    assert parse(just, steps)["step"] == 6
    assert parse(dict(just, shown_ms=1000 * REACTION), steps)["step"] == 7
    assert parse(dict(just, step=6, shown_ms=0), steps)["step"] == 6      # nothing before 6 was shown


def test_a_critique_of_a_decision_that_did_not_ask_is_refused_as_the_learner_would():
    """Budget mode: ``requests`` as :func:`messages.remember_request` fills it from irldc/critique_request."""
    requests = {}
    m.remember_request(requests, m.pack_critique_request(m.CritiqueRequest(7, False)))
    for step in (7, m.LATEST):                         # named, or the latest decision (7)
        with pytest.raises(m.MessageError) as refused:
            parse_command(json.dumps({"type": "critique", "value": "good", "step": step}), 5, max_bytes=4096,
                          known_steps=[6, 7], requests=requests)
        assert refused.value.reason == "not_requested"
        assert "step 7" in str(refused.value) and "did not ask" in str(refused.value)
    # a decision that asks takes its critique; while requests come, one whose request is late does not
    m.remember_request(requests, m.pack_critique_request(m.CritiqueRequest(8, True)))
    got = parse_command(json.dumps({"type": "critique", "value": "bad", "step": 8}), 5, max_bytes=4096,
                        known_steps=[6, 7, 8], requests=requests)
    assert got == {"type": "critique", "step": 8, "value": m.BAD}
    with pytest.raises(m.MessageError) as pending:
        parse_command(json.dumps({"type": "critique", "value": "bad", "step": 9}), 5, max_bytes=4096,
                      known_steps=[7, 8, 9], requests=requests)
    assert pending.value.reason == "request_pending"
    # without budget mode (no request at all) every decision takes one
    got = parse_command(json.dumps({"type": "critique", "value": "good", "step": 6}), 5, max_bytes=4096,
                        known_steps=[6], requests={})
    assert got == {"type": "critique", "step": 6, "value": m.GOOD}


@pytest.mark.parametrize("raw, reason", [
    (b"\x00\x9f", "binary"),
    ("{" + "x" * 5000, "oversized"),
    ("good", "not_json"),
    ("[" * 3000, "not_json"),
    ([1, 2], "bad_layout"),
    ({"value": "good"}, "bad_layout"),
    ({"type": "reboot"}, "unknown_type"),
    ({"type": "critique", "value": 1}, "bad_value"),
    ({"type": "critique", "value": ["good"]}, "bad_value"),
    ({"type": "mode", "mode": {"learn": 1}}, "bad_value"),
    ({"type": "critique", "value": "good", "step": "7"}, "bad_step"),
    ({"type": "critique", "value": "good", "step": True}, "bad_step"),
    ({"type": "critique", "value": "good", "step": 8}, "unknown_step"),
    ({"type": "critique", "value": "good", "step": 7, "shown_ms": -1}, "bad_value"),
    ({"type": "critique", "value": "good", "step": 7, "shown_ms": "300"}, "bad_value"),
    ({"type": "critique", "value": "good", "step": 7, "shown_ms": float("nan")}, "bad_value"),
    ({"type": "critique", "value": "good", "step": 7, "shown_ms": True}, "bad_value"),
    ({"type": "action", "action": 5}, "out_of_range"),
    ({"type": "action", "action": -1}, "out_of_range"),
    ({"type": "action", "action": 1.0}, "bad_value"),
    ({"type": "mode", "mode": "LEARN"}, "bad_value"),
])
def test_anything_else_is_a_message_error_with_its_reason(raw, reason):
    with pytest.raises(m.MessageError) as refused:
        parse(raw)
    assert refused.value.reason == reason


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_the_page_has_the_keyboard_teachers_keys_and_arrows_for_every_action(kind):
    keys = key_map(kind)
    assert sorted(KINDS[kind].keys.values()) == list(range(5))        # a letter for every action
    for key, action in KINDS[kind].keys.items():
        assert keys[key] == {"type": "action", "action": action}
    for key, (_, word) in CRITIQUE_KEYS.items():
        assert keys[key] == {"type": "critique", "value": word}
    for key, mode in MODE_KEYS.items():
        assert keys[key] == {"type": "mode", "mode": mode}
    arrows = {keys[k]["action"] for k in ("ArrowUp", "ArrowDown", "ArrowLeft", "ArrowRight")}
    assert arrows == {0, 1, 2, 3}
