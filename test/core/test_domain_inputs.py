"""Hostile domain files (issue 12): every one is a DomainError naming file and field, fast, no traceback."""

import json
import os
import subprocess
import sys
import time

import pytest
import yaml

from irldc_core import DomainError, GridWorld, load_domain
from irldc_core.domains.highway import HighwayWorld
from irldc_core.domains.spec import MAX_FILE_BYTES, builtin_domain_path
from irldc_core.limits import MAX_ELEMENTS


def shipped(domain, /, **changes):
    data = yaml.safe_load(builtin_domain_path(domain).read_text())
    data.update(changes)
    return data


def write(tmp_path, data, name="d.yaml"):
    path = tmp_path / name
    path.write_text(data if isinstance(data, str) else yaml.safe_dump(data, sort_keys=False))
    return path


def refused(path, field=None, match=None):
    with pytest.raises(DomainError, match=match) as info:
        load_domain(path)
    assert str(path) in str(info.value) and "\n" not in str(info.value)
    if field is not None:
        assert info.value.field == field
    return info.value


def test_yaml_nested_20000_deep_is_one_error(tmp_path):
    path = write(tmp_path, "name: " + "[" * 20000 + "]" * 20000 + "\n")
    refused(path, match="nested too deeply")


def test_a_1x1_grid_whose_only_cell_is_the_goal_has_no_start(tmp_path):
    data = shipped("grid_10x10", rows=1, cols=1, cells=["*"])
    data.pop("true_theta")
    refused(write(tmp_path, data), "start", "every cell is a goal")
    # with a start cell listed it is a (trivial) domain
    assert GridWorld(load_domain(write(tmp_path, dict(data, start=[[0, 0]]), "ok.yaml"))).n_states == 1


@pytest.mark.parametrize("field, value, problem", [
    ("gamma", "abc", "expected a finite number"),
    ("gamma", float("nan"), "expected a finite number"),
    ("gamma", 1.5, r"must be in \[0, 1\)"),
    ("gamma", 10 ** 400, "expected a finite number"),
    ("features", 5, "expected a list"),
    ("features", ["collision", 3], "distinct names"),
    ("window", 200, "too large: .* states × 5 actions"),
    ("window", "3", "expected an integer"),
    ("speeds", {1: 1, 2: 2}, "needs a name"),
    ("style", [1], "not one of the styles"),
    ("styles", {"s": {"collision": 1e300}}, "at most"),
    ("actions", "left", "list of action names"),
    ("arrival", float("nan"), "probability"),
    ("arrival", 1.0, "probability below 1"),          # found by the fuzzer: three empty lanes, no next state
    ("colour", "red", "unknown key"),
])
def test_bad_highway_keys_are_refused_at_load_time(tmp_path, field, value, problem):
    err = refused(write(tmp_path, shipped("highway", **{field: value})), match=problem)
    assert err.field.split(".")[0] == field


@pytest.mark.parametrize("field, value, problem", [
    ("name", "", "printable"),
    ("name", "a\nb", "printable"),
    ("rows", True, "expected an integer"),
    ("failure", float("inf"), "finite"),
    ("true_theta", {"goal": 1e300}, "at most"),
    ("goal", "goal", "list of feature names"),
    ("start", "everywhere", "uniform"),
    ("legend", [1], "expected a mapping"),
    ("lava", 1, "unknown key"),
])
def test_bad_grid_keys_name_the_field(tmp_path, field, value, problem):
    refused(write(tmp_path, shipped("grid_10x10", **{field: value})), field, problem)


def test_a_key_with_a_newline_is_still_one_line(tmp_path):
    data = shipped("grid_10x10")
    data["3\n: x"] = 1                                  # found by the fuzzer
    err = refused(write(tmp_path, data), match="unknown key")
    assert "\\n" in str(err)


def test_a_huge_grid_is_refused_in_one_line_before_anything_is_allocated(tmp_path):
    data = shipped("grid_10x10", rows=1000, cols=1000, cells=["." * 1000] * 1000)
    path = write(tmp_path, data)
    t0 = time.perf_counter()
    err = refused(path, "rows", f"too large: 1000000 states × 5 actions .* more than the {MAX_ELEMENTS}")
    assert "at most 200000 states" in str(err)
    assert time.perf_counter() - t0 < 10
    # the size is refused from rows and cols alone: the cells are never looked at
    refused(write(tmp_path, shipped("grid_10x10", rows=10 ** 6, cols=10 ** 6), "big.yaml"), "rows", "too large")


def test_an_arena_counts_its_headings_in_the_size(tmp_path):
    data = shipped("arena_a", rows=250, cols=250, cells=["w" * 250] * 250)
    refused(write(tmp_path, data), "rows", r"250000 states")


def test_a_fifo_is_refused_at_once_and_a_huge_file_unread(tmp_path):
    fifo = tmp_path / "domain.yaml"
    os.mkfifo(fifo)
    t0 = time.perf_counter()
    refused(fifo, match="not a regular file")
    assert time.perf_counter() - t0 < 5
    big = tmp_path / "big.yaml"
    with open(big, "wb") as f:
        f.truncate(MAX_FILE_BYTES + 1)
    refused(big, match="more than the")


def test_yaml_values_python_refuses_are_one_error(tmp_path):
    refused(write(tmp_path, "name: x\nkind: grid\nrows: " + "9" * 5000 + "\n"), match="not valid YAML")
    refused(write(tmp_path, "name: 2001-13-45\n", "date.yaml"), match="not valid YAML")


def test_the_highway_cli_says_one_line_for_a_bad_file(tmp_path):
    path = write(tmp_path, shipped("highway", gamma="abc"))
    proc = subprocess.run([sys.executable, "-m", "irldc_core.domains.highway_cli", "--domain", str(path)],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode != 0 and "Traceback" not in proc.stderr
    assert proc.stderr.strip().splitlines() == [f"irldc-highway: {path}: gamma: expected a finite number, got 'abc'"]


def test_the_shipped_domains_still_load():
    for name in ("grid_10x10", "arena_a", "arena_b", "highway"):
        assert load_domain(name).name == name
    assert HighwayWorld().n_states == 3 * 2 * 4 ** 3


@pytest.mark.parametrize("prog, module", [("irldc-teach", "irldc_core.cli"),
                                          ("irldc-highway", "irldc_core.domains.highway_cli")])
@pytest.mark.parametrize("flag, value, expected", [
    ("--demo-weight", "0", "a number in 0.001..1000"), ("--demo-weight", "-1", "a number in 0.001..1000"),
    ("--demo-weight", "nan", "a number in 0.001..1000"), ("--demo-weight", "inf", "a number in 0.001..1000"),
    ("--demo-weight", "5000", "a number in 0.001..1000"),
    ("--beta", "0", "a number in 0.001..1000"), ("--beta", "-inf", "a number in 0.001..1000"),
    ("--beta", "nan", "a number in 0.001..1000"), ("--beta", "1e6", "a number in 0.001..1000"),
    ("--epsilon", "0.995", "a number in 0..0.99"), ("--epsilon", "-0.1", "a number in 0..0.99"),
    ("--epsilon", "1", "a number in 0..0.99"),
    ("--batch", "0", "an integer in 1..100000"), ("--batch", "100001", "an integer in 1..100000"),
])
def test_a_flag_of_the_estimator_out_of_its_range_is_one_line(prog, module, flag, value, expected, capsys):
    """The flags share the estimator's parameter ranges (irldc_core.estimator.PARAMETERS, as the nodes declare them):
    one line naming the flag, exit 2, before anything is built. In this process through the program's own
    ``main(argv)`` (what its console script calls); test_the_highway_cli_says_one_line_for_a_bad_file runs one
    program as its own process."""
    import importlib
    entry = getattr(importlib.import_module(module), "teach_main" if prog == "irldc-teach" else "main")
    assert entry([f"{flag}={value}"]) == 2
    captured = capsys.readouterr()
    parsed = int(value) if flag == "--batch" else float(value)
    assert captured.err.strip().splitlines() == [f"{prog}: {flag}: expected {expected}, got {parsed!r}"]
    assert captured.out == ""                   # refused before the domain is loaded or a fit runs


def test_irldc_teach_refuses_a_seed_or_an_out_folder_it_cannot_use_before_it_runs(tmp_path, capsys):
    from irldc_core.cli import teach_main

    afile = tmp_path / "afile"
    afile.write_text("kept")
    for argv, problem in ((["--seed", "-1"], "irldc-teach: --seed -1: must be 0..4294967295"),
                          (["--out", str(afile)], f"irldc-teach: --out {afile}: a file, not a folder"),
                          (["--out", str(afile / "x")], f"irldc-teach: --out {afile / 'x'}: cannot be made a folder")):
        assert teach_main(argv + ["--no-progress"]) == 2
        captured = capsys.readouterr()
        assert captured.err.startswith(problem) and len(captured.err.splitlines()) == 1 and captured.out == ""
    assert afile.read_text() == "kept"


def test_irldc_highway_never_writes_over_a_record(tmp_path):
    """A person's teaching record is never replaced: an existing --out is refused before the session starts,
    and a file that appears at that name meanwhile is kept (the session goes to a free name beside it)."""
    from irldc_core.domains.highway_cli import HighwayTeaching

    earlier = tmp_path / "monday.json"
    earlier.write_text('{"demos": [[1, 2]]}')
    proc = subprocess.run([sys.executable, "-m", "irldc_core.domains.highway_cli", "--out", str(earlier)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and proc.stderr.strip().splitlines() == [
        f"irldc-highway: --out {earlier}: exists (another session's record?): not overwriting it; choose another --out"]
    teaching = HighwayTeaching(HighwayWorld(), None, earlier)
    first = teaching.save()
    assert teaching.out == tmp_path / "monday-2.json" and earlier.read_text() == '{"demos": [[1, 2]]}'
    teaching.session.demos.append((3, 4))
    teaching.save()                                  # its own record, brought up to date
    assert json.loads(teaching.out.read_text())["demos"] == [[3, 4]] and first["demos"] == []
    assert sorted(p.name for p in tmp_path.iterdir()) == ["monday-2.json", "monday.json"]


def test_irldc_teach_never_replaces_a_run_with_other_settings(tmp_path, capsys):
    from irldc_core.cli import teach_main

    run = ["--budget", "10", "--no-progress", "--out", str(tmp_path)]
    assert teach_main(run) == 0
    def files():                                                   # run.json, curve.png and the event log
        return {str(p.relative_to(tmp_path)): p.read_bytes() for p in tmp_path.rglob("*") if p.is_file()}

    before = files()
    capsys.readouterr()
    assert teach_main(run[:1] + ["20"] + run[2:]) == 2
    assert capsys.readouterr().err.strip().splitlines() == [
        f"irldc-teach: --out: {tmp_path / 'run.json'} holds a run with other settings (budget 10); this run would "
        "replace it: choose another --out"]
    assert files() == before
    assert teach_main(run) == 0                                    # the same settings: a re-run


def test_irldc_teach_fits_at_the_demo_weight_it_is_given(tmp_path):
    from irldc_core.cli import teach_main
    for weight in ("1", "0.25"):
        out = tmp_path / weight
        assert teach_main(["--budget", "20", "--out", str(out), "--no-progress", "--demo-weight", weight]) == 0
        assert json.loads((out / "run.json").read_text())["demo_weight"] == float(weight)
    curves = [json.loads((tmp_path / w / "run.json").read_text())["curve"] for w in ("1", "0.25")]
    assert curves[0][0] == curves[1][0] and curves[0] != curves[1]    # stage 1 alike, then the weight tells
