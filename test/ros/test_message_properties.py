"""Properties of the message validators (irldc_ros.messages), on generated messages (hypothesis): whatever a
message holds, ``unpack_*`` returns an in-range record or raises :class:`MessageError` with a known diagnostics
reason — never another exception — and every valid record survives pack → unpack unchanged. Plain functions,
no DDS; deterministic (``derandomize``, no example database).
"""

import numpy as np
from hypothesis import given, settings, strategies as st
from std_msgs.msg import Float64MultiArray, Int32, Int32MultiArray, MultiArrayDimension, String, UInt8

from irldc_ros import messages as m

CASES = settings(max_examples=150, deadline=None, derandomize=True, database=None)
REASONS = {"oversized", "wrong_length", "bad_layout", "out_of_range", "bad_step", "bad_value", "not_finite",
           "bad_session"}
INT32 = st.integers(-2 ** 31, m.INT32_MAX)
STEPS = st.integers(0, m.INT32_MAX)
sizes = st.tuples(st.integers(1, 50), st.integers(1, 8))         # (n_states, n_actions)
table_sizes = st.tuples(st.integers(1, 10), st.integers(1, 6))   # small enough to draw every entry


def checked(unpack, *args, **kwargs):
    """``unpack``'s record, or None when it refused the message with a MessageError of a known reason."""
    try:
        return unpack(*args, **kwargs)
    except m.MessageError as exc:
        assert exc.reason in REASONS, exc.reason
        assert str(exc) and "\n" not in str(exc)
        return None


# ---------------------------------------------------------------- generated messages
def labels(fields):
    """A layout's first label: absent, empty, the contract's, or another."""
    return st.none() | st.just("") | st.just(",".join(fields)) | st.text(max_size=20)


@st.composite
def layouts(draw, fields):
    label = draw(labels(fields))
    dims = [] if label is None else [(label, draw(st.integers(0, 100)), draw(st.integers(0, 100)))]
    dims += draw(st.lists(st.tuples(st.text(max_size=8), st.integers(0, 100), st.integers(0, 100)), max_size=2))
    return dims


def with_layout(msg, dims):
    for label, size, stride in dims:
        msg.layout.dim.append(MultiArrayDimension(label=label, size=size, stride=stride))
    return msg


@st.composite
def int_arrays(draw, fields, limits=(1,)):
    """Int32MultiArrays near the contract's: values at the edges of the ranges (``-1, 0`` and
    ``limit − 1, limit`` of each of ``limits``), small or any int32; the right length, any length, or a
    valid-looking record (small non-negative values) with one value more or fewer."""
    edges = sorted({v for limit in limits for v in (limit - 1, limit)} | {-2, -1, 0, 1, 2, 3})
    near = st.sampled_from(edges) | st.integers(-3, 60) | INT32
    exact = st.lists(near, min_size=len(fields), max_size=len(fields))
    small = st.lists(st.integers(0, 1), min_size=len(fields), max_size=len(fields))
    off_by_one = st.tuples(small, st.booleans()).map(lambda t: t[0] + [0] if t[1] else t[0][:-1])
    data = draw(exact | st.lists(near, max_size=10) | off_by_one)
    return with_layout(Int32MultiArray(data=data), draw(layouts(fields)))


def sized_int_arrays(fields):
    """``((n_states, n_actions), message)`` with the message's values at the edges of those sizes."""
    return sizes.flatmap(lambda size: st.tuples(st.just(size), int_arrays(fields, size)))


@st.composite
def float_arrays(draw, n, k):
    value = st.floats(-2.0, 2.0) | st.floats(allow_nan=True, allow_infinity=True) | st.just(1.0 / k)
    data = draw(st.lists(value, min_size=n * k, max_size=n * k) | st.lists(value, max_size=n * k + 3))
    labelled = draw(st.sampled_from(("none", "table", "other")))
    dims = {"none": [], "table": [("state", n, n * k), ("action", k, k)]}.get(labelled) or draw(layouts(("x",)))
    return with_layout(Float64MultiArray(data=data), dims)


# ---------------------------------------------------------------- malformed input: MessageError, nothing else
@CASES
@given(sized_int_arrays(m.DECISION_FIELDS))
def test_a_decision_is_in_range_or_refused(case):
    (n, k), msg = case
    d = checked(m.unpack_decision, msg, n, k)
    assert d is None or (list(d) == list(msg.data) and d.step >= 0 and 0 <= d.state < n and 0 <= d.action < k)


@CASES
@given(int_arrays(m.CRITIQUE_FIELDS))
def test_a_critique_is_in_range_or_refused(msg):
    c = checked(m.unpack_critique, msg)
    assert c is None or (list(c) == list(msg.data) and c.step >= m.LATEST and c.value in (m.GOOD, m.BAD))


@CASES
@given(sized_int_arrays(m.EXPERIENCE_FIELDS), st.booleans())
def test_an_experience_record_is_in_range_or_refused(case, mode_changes):
    (n, k), msg = case
    e = checked(m.unpack_experience, msg, n, k, mode_changes=mode_changes)
    if isinstance(e, m.ModeChange):
        assert mode_changes and list(msg.data) == [e.step, -1, m.MODES.index(e.mode), -1, 0, m.MODE_CHANGE]
    elif e is not None:
        assert list(e) == list(msg.data) and e.step >= 0 and 0 <= e.state < n and 0 <= e.action < k and 0 <= e.next_state < n
        assert e.critique in (m.GOOD, m.BAD, m.NO_CRITIQUE) and e.source in (m.DEMONSTRATION, m.OWN)


@CASES
@given(table_sizes.flatmap(lambda size: st.tuples(st.just(size), float_arrays(*size))))
def test_a_policy_or_query_table_is_a_valid_table_or_refused(case):
    (n, k), msg = case
    pi = checked(m.unpack_policy, msg, n, k)
    if pi is not None:
        assert pi.shape == (n, k) and np.all(np.isfinite(pi)) and np.all(pi >= 0)
        np.testing.assert_allclose(pi.sum(axis=1), 1.0, atol=1e-6)
    table = checked(m.unpack_query, msg, n, k)
    assert table is None or (table.shape == (n, k) and np.all(np.isfinite(table)) and np.all(table >= 0))


@CASES
@given(st.integers(1, 6).flatmap(lambda m_: st.tuples(st.just(m_), float_arrays(m_, 1))))
def test_a_reward_is_finite_weights_or_refused(case):
    n_features, msg = case
    names = [f"f{i}" for i in range(n_features)]
    theta = checked(m.unpack_reward, msg, names)
    assert theta is None or (theta.shape == (n_features,) and np.all(np.isfinite(theta)))


@CASES
@given(st.text(max_size=60) | st.sampled_from(m.MODES).map(lambda s: f" {s}\n"))
def test_a_mode_is_one_of_the_modes_or_refused(text):
    mode = checked(m.unpack_mode, String(data=text))
    assert mode is None or mode in m.MODES


@CASES
@given(st.integers(0, 255), st.integers(-2, 52) | INT32, sizes)
def test_an_action_or_state_is_in_range_or_refused(action, state, size):
    n, k = size
    a = checked(m.unpack_action, UInt8(data=action), k)
    assert a is None or 0 <= a < k
    s = checked(m.unpack_state, Int32(data=state), n)
    assert s is None or 0 <= s < n


json_values = st.recursive(st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=70),
                           lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=8), inner,
                                                                                       max_size=3), max_leaves=6)
session_keys = st.sampled_from(("id", "domain", "domain_file", "started", "domain_sha256",
                                "transition_model_sha256", "next_step", "parameters"))
parameter_keys = st.sampled_from(sorted(m.SESSION_PARAMETERS) + ["batch_mode", "transition_model", "other"])


@CASES
@given(st.dictionaries(session_keys, json_values | st.dictionaries(parameter_keys, json_values, max_size=4)),
       st.sampled_from(("a" * 64, "0123456789abcdef" * 4)))
def test_a_session_record_is_checked_or_refused(header, digest):
    header.setdefault("domain_sha256", digest)
    out = checked(m.validate_session_record, header)
    assert out is None or set(out) == set(header)


@CASES
@given(st.dictionaries(st.sampled_from(m.EXPERIENCE_FIELDS), st.integers(-3, 60) | json_values, min_size=4),
       sizes)
def test_a_logged_experience_is_in_range_or_a_value_error(obj, size):
    n, k = size
    try:
        e = m.experience_from_json(obj, n, k)
    except ValueError as exc:
        assert str(exc) and "\n" not in str(exc)
        return
    assert 0 <= e.state < n and 0 <= e.action < k and 0 <= e.next_state < n


# ---------------------------------------------------------------- valid records round-trip
@st.composite
def experiences(draw, n, k):
    state, next_state = draw(st.integers(0, n - 1)), draw(st.integers(0, n - 1))
    return m.Experience(draw(STEPS), state, draw(st.integers(0, k - 1)), next_state,
                        draw(st.sampled_from((m.GOOD, m.BAD, m.NO_CRITIQUE))),
                        draw(st.sampled_from((m.DEMONSTRATION, m.OWN))))


@CASES
@given(sizes.flatmap(lambda size: st.tuples(st.just(size), experiences(*size))), st.data())
def test_every_valid_record_round_trips(case, data):
    (n, k), e = case
    for mode_changes in (False, True):
        assert m.unpack_experience(m.pack_experience(e), n, k, mode_changes=mode_changes) == e
    assert m.experience_from_json(e._asdict(), n, k) == e
    d = m.Decision(e.step, e.state, e.action)
    assert m.unpack_decision(m.pack_decision(d), n, k) == d
    c = m.Critique(data.draw(st.integers(m.LATEST, m.INT32_MAX)), data.draw(st.sampled_from((m.GOOD, m.BAD))))
    assert m.unpack_critique(m.pack_critique(c)) == c
    change = m.ModeChange(e.step, data.draw(st.sampled_from(m.MODES)))
    assert m.unpack_experience(m.pack_mode_change(change), n, k, mode_changes=True) == change
    assert m.unpack_mode(m.pack_mode(change.mode)) == change.mode
    assert m.unpack_action(m.pack_action(e.action), k) == e.action
    assert m.unpack_state(m.pack_state(e.state), n) == e.state


@CASES
@given(sizes.flatmap(lambda size: st.tuples(st.just(size), experiences(*size))), st.integers(-6, 4).filter(bool),
       st.booleans())
def test_a_valid_record_with_values_added_or_missing_is_refused_by_its_length(case, change, labelled):
    (n, k), e = case
    values = list(e) + [0] * change if change > 0 else list(e)[:len(e) + change]
    msg = Int32MultiArray(data=values)
    if labelled:
        msg = with_layout(msg, [(",".join(m.EXPERIENCE_FIELDS), len(values), len(values))])
    try:
        m.unpack_experience(msg, n, k, mode_changes=True)
    except m.MessageError as exc:
        assert exc.reason == ("oversized" if len(values) > len(e) else "wrong_length")
    else:
        raise AssertionError(f"{values} accepted as an experience record")


@CASES
@given(table_sizes, st.data())
def test_every_valid_table_and_reward_round_trips(size, data):
    n, k = size
    weights = np.array(data.draw(st.lists(st.floats(1e-3, 1e3), min_size=n * k, max_size=n * k))).reshape(n, k)
    pi = weights / weights.sum(axis=1, keepdims=True)
    np.testing.assert_array_equal(m.unpack_policy(m.pack_policy(pi), n, k), pi)
    np.testing.assert_array_equal(m.unpack_query(m.pack_query(weights), n, k), weights)
    theta = np.array(data.draw(st.lists(st.floats(-1e6, 1e6), min_size=1, max_size=8)))
    names = [f"feature {i}" for i in range(len(theta))]
    np.testing.assert_array_equal(m.unpack_reward(m.pack_reward(theta, names), names), theta)
