"""The estimator's session log (irldc_ros.experience_log): durable lines, torn tails cut on reload."""

from irldc_ros import experience_log as xlog
from irldc_ros.messages import Experience

E1 = Experience(0, 1, 2, 3, 0, 0)
E2 = Experience(1, 3, 4, 3, -1, 1)


def test_a_log_reloads_its_header_experience_and_updates(tmp_path):
    log = xlog.ExperienceLog.create(tmp_path, {"domain_sha256": "abc"})
    log.append_experience(E1)
    log.append_update(xlog.Update(1, [0.5, -1.0], -2.0, 0.1))
    log.append_experience(E2)
    log.close()
    loaded = xlog.load(log.path)
    assert loaded.header["domain_sha256"] == "abc"
    assert loaded.experience == [E1, E2]
    assert loaded.updates == [xlog.Update(1, [0.5, -1.0], -2.0, 0.1)]
    assert loaded.warnings == []


def test_a_torn_last_line_is_reported_and_cut_so_the_log_can_grow_again(tmp_path):
    log = xlog.ExperienceLog.create(tmp_path, {})
    log.append_experience(E1)
    log.close()
    with open(log.path, "ab") as f:
        f.write(b'{"kind": "experience", "st')
    loaded = xlog.load(log.path)
    assert loaded.experience == [E1] and "torn last line" in loaded.warnings[0]
    again = xlog.ExperienceLog(log.path)
    again.append_experience(E2)
    again.close()
    assert xlog.load(log.path).experience == [E1, E2]


def test_a_bad_line_inside_is_skipped_with_its_line_number(tmp_path):
    log = xlog.ExperienceLog.create(tmp_path, {})
    log.append_experience(E1)
    log.close()
    with open(log.path, "a") as f:
        f.write('{"kind": "experience", "step": "x"}\n')
    loaded = xlog.load(log.path)
    assert loaded.experience == [E1]
    assert "line 3" in loaded.warnings[0]


def test_each_session_gets_its_own_file_and_the_latest_is_found(tmp_path):
    first = xlog.ExperienceLog.create(tmp_path, {})
    second = xlog.ExperienceLog.create(tmp_path, {})
    assert first.path != second.path
    assert xlog.latest_session(tmp_path) == second.path
