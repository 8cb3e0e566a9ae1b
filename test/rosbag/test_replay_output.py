"""``irldc-replay``'s result file and its notes (review 5: D7, D8, D12): it never writes into a bag nor over
a file that is not an earlier result, the default name is one per bag and session, and the steps a bag
lacks are said."""

import json
import os
import shutil

import pytest

from bag_helpers import BAGS, run_tool

from irldc_ros import bagio, replay

EXPERIENCE = "/irldc/experience"
SESSION = "/irldc/session"
SHORT_SESSION = "session-20261215T085920-000"      # grid_short's (and grid_good's) session id


def rewritten(path, drop=(), change=None, fixture="grid_short"):
    """A copy of ``fixture`` written with the recorder's writer, without the experience records whose
    step is in ``drop`` (a recorder that started late or lost messages), its session record changed by
    ``change(header)``."""
    src = bagio.open_bag(BAGS / fixture)
    store = bagio.typestore()
    String = store.types["std_msgs/msg/String"]
    messages = []
    for msg in src.messages:
        if msg.topic == EXPERIENCE and int(bagio.deserialize(src.path, msg, store).data[0]) in drop:
            continue
        if msg.topic == SESSION and change is not None:
            header = json.loads(bagio.deserialize(src.path, msg, store).data)
            change(header)
            msg = msg._replace(raw=bytes(store.serialize_cdr(String(data=json.dumps(header)), msg.msgtype)))
        messages.append(msg)
    used = {msg.topic for msg in messages}
    with bagio.SessionBagWriter(path, "mcap") as bag:
        for topic, msgtype in src.topics.items():
            if topic in used:
                bag.add_topic(topic, msgtype, (src.qos.get(topic) or [bagio.bag_qos(10)])[0])
        for msg in messages:
            bag.write(msg.topic, msg.t_ns, msg.raw)
    return path


def replay_main(capsys, *args):
    """``irldc-replay ARGS`` in this process: (exit status, stdout, stderr)."""
    status = replay.main([*map(str, args), "--no-progress"])
    out = capsys.readouterr()
    return status, out.out, out.err


def one_line(err):
    line, = err.strip().splitlines()
    assert "Traceback" not in err
    return line


# ------------------------------------------------------------------ D7: never over a recording
def test_the_bags_own_metadata_is_never_written_over(tmp_path, capsys):
    bag = tmp_path / "ow"
    shutil.copytree(BAGS / "grid_short", bag)
    before = {p.name: p.read_bytes() for p in bag.iterdir()}
    status, _, err = replay_main(capsys, bag, "--json", bag / "metadata.yaml")
    assert status == 1
    assert one_line(err) == (f"irldc-replay: {bag / 'metadata.yaml'}: is in the bag {bag}: "
                             "irldc-replay never writes into a recording")
    status, _, err = replay_main(capsys, bag, "--json", bag / "new.json")      # nor a new file in it
    assert status == 1 and "never writes into a recording" in one_line(err)
    assert {p.name: p.read_bytes() for p in bag.iterdir()} == before
    bagio.open_bag(bag)                                                         # still a bag


def test_a_session_log_is_never_written_over_by_the_built_program(tmp_path):
    log = tmp_path / "logs" / "session-20261215T085920-000.jsonl"
    log.parent.mkdir()
    log.write_text('{"kind": "header", "id": "s"}\n{"kind": "record", "step": 0}\n')
    before = log.read_bytes()
    proc = run_tool("irldc-replay", BAGS / "grid_short", "--json", log, "--no-progress")
    assert proc.returncode == 1 and proc.stdout == ""          # refused before the bag is read
    assert one_line(proc.stderr) == (f"irldc-replay: {log}: exists and is not an irldc-replay result: "
                                     "not writing over it (pass another --json)")
    assert log.read_bytes() == before and os.listdir(log.parent) == [log.name]


@pytest.mark.parametrize("target, problem", [
    ("dir", "exists and is a directory: not writing there"),
    ("/dev/null", "exists and is not a regular file: not writing there"),
    ("link", "is a symbolic link: not writing through it"),
])
def test_what_is_not_a_regular_file_is_not_written_over(tmp_path, capsys, target, problem):
    (tmp_path / "dir").mkdir()
    (tmp_path / "r.json").write_text(json.dumps({replay.RESULT_MARKER: 1}))
    (tmp_path / "link").symlink_to(tmp_path / "r.json")
    out = target if target.startswith("/") else tmp_path / target
    status, _, err = replay_main(capsys, BAGS / "grid_short", "--json", out)
    assert status == 1 and one_line(err).startswith(f"irldc-replay: {out}: {problem}")


def test_an_earlier_result_is_replaced_atomically(tmp_path, capsys):
    out = tmp_path / "r.json"
    assert replay_main(capsys, BAGS / "grid_short", "--json", out)[0] == 0
    first = json.loads(out.read_text())
    assert first[replay.RESULT_MARKER] == replay.RESULT_FORMAT
    status, stdout, _ = replay_main(capsys, BAGS / "grid_short", "--json", out, "--schedule", "final")
    assert status == 0 and stdout.rstrip().endswith(f"wrote {out}")
    assert json.loads(out.read_text())["schedule"] == "final"
    assert os.listdir(tmp_path) == ["r.json"]                  # no temporary file left beside it


def test_a_result_from_before_the_marker_is_recognised_by_its_keys(tmp_path, capsys):
    out = tmp_path / "old.json"
    old = {key: None for key in replay.LEGACY_RESULT_KEYS}
    out.write_text(json.dumps(old))
    assert replay_main(capsys, BAGS / "grid_short", "--json", out)[0] == 0
    del old["theta"]
    out.write_text(json.dumps(old))                             # a key short: some other JSON
    status, _, err = replay_main(capsys, BAGS / "grid_short", "--json", out)
    assert status == 1 and "is not an irldc-replay result" in err


def test_two_bags_of_one_name_get_two_default_results(tmp_path, capsys, monkeypatch):
    """bags/a/monday and bags/b/monday (here: two copies of one session) do not share a result; replaying
    one again replaces its own."""
    monkeypatch.chdir(tmp_path)
    a, b = tmp_path / "a" / "monday", tmp_path / "b" / "monday"
    shutil.copytree(BAGS / "grid_short", a)
    rewritten(b, drop={39})
    first = tmp_path / "out" / "replay" / f"monday-{SHORT_SESSION}.json"
    second = first.with_name(f"monday-{SHORT_SESSION}-2.json")
    for bag, out in ((a, first), (b, second), (a, first)):
        status, stdout, _ = replay_main(capsys, bag)
        assert status == 0 and stdout.rstrip().endswith(f"wrote {out.relative_to(tmp_path)}")
        assert json.loads(out.read_text())["bag_dir"] == str(bag)
    assert sorted(os.listdir(first.parent)) == sorted([first.name, second.name])
    assert json.loads(first.read_text())["records"] == 39 and json.loads(second.read_text())["records"] == 38


def test_the_default_name_names_the_session(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    bag = rewritten(tmp_path / "monday", change=lambda h: h.update(id="session-20270101T000000-000"))
    status, stdout, _ = replay_main(capsys, bag)
    assert status == 0 and stdout.rstrip().endswith("wrote out/replay/monday-session-20270101T000000-000.json")


# ------------------------------------------------------------------ D8: steps the bag lacks
def test_a_recorder_started_late_is_a_note_naming_the_steps_and_a_count(tmp_path, capsys):
    bag = rewritten(tmp_path / "late", drop=range(10))
    out = tmp_path / "late.json"
    status, stdout, _ = replay_main(capsys, bag, "--json", out)
    assert status == 0
    assert "  note: steps 0–9 are not in the bag (recorder started late?): θ is fitted without them" in stdout
    result = json.loads(out.read_text())
    assert result["missing_steps"] == 10 and result["missing_ranges"] == [[0, 9]]
    assert result["records"] == 30


def test_gaps_are_a_note_with_their_count(tmp_path, capsys):
    bag = rewritten(tmp_path / "gaps", drop={20, 21, 22, 30})
    out = tmp_path / "gaps.json"
    status, stdout, _ = replay_main(capsys, bag, "--json", out)
    assert status == 0
    assert ("  note: 4 steps in 2 gaps are not in the bag (first: steps 20–22; recorder lost messages?): "
            "θ is fitted without them") in stdout
    result = json.loads(out.read_text())
    assert result["missing_steps"] == 4 and result["missing_ranges"] == [[20, 22], [30, 30]]


def test_a_bag_of_a_resumed_session_says_where_the_earlier_steps_are(tmp_path, capsys):
    bag = rewritten(tmp_path / "resumed", drop=range(10), change=lambda h: h.update(next_step=10))
    status, stdout, _ = replay_main(capsys, bag, "--json", "-")
    assert status == 0
    assert ("  note: steps 0–9 are not in the bag (the session was resumed at step 10; the earlier ones are "
            "in its session log)") in stdout


def test_steps_before_the_sessions_first_step_are_not_missing(tmp_path, replayed):
    bag = rewritten(tmp_path / "reset", drop=range(10), change=lambda h: h.update(first_step=10))
    assert replayed(bag)["missing_steps"] == 0


def test_a_complete_bag_has_no_note(replayed):
    result = replayed(BAGS / "grid_short")
    assert result["missing_steps"] == 0 and result["missing_ranges"] == []
    assert "not in the bag" not in replay.report(result)


def test_a_skipped_record_is_in_the_bag_not_missing(replayed):
    result = replayed(BAGS / "state_out_of_range", "--skip-invalid")
    assert len(result["rejected"]) == 1 and result["missing_steps"] == 0


# ------------------------------------------------------------------ D12: the words of a refusal
def test_a_json_path_under_a_file_says_not_a_directory(tmp_path, capsys):
    (tmp_path / "afile").write_text("x")
    out = tmp_path / "afile" / "x.json"
    status, _, err = replay_main(capsys, BAGS / "grid_short", "--json", out)
    assert status == 1
    assert one_line(err) == f"irldc-replay: {out}: cannot write: {tmp_path / 'afile'} is not a directory"


@pytest.mark.parametrize("flag, bag", [("--transition-model", "arena_a"), ("--domain", "grid_short")])
def test_a_model_or_domain_that_is_not_a_regular_file_says_so(capsys, flag, bag):
    status, _, err = replay_main(capsys, BAGS / bag, flag, "/dev/zero", "--json", "-")
    assert status == 1
    line = one_line(err)
    assert line.startswith(f"irldc-replay: {BAGS / bag}: ") and "/dev/zero (not a regular file)" in line
