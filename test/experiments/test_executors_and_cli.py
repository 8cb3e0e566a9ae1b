"""One code path for the local pool and a Dask cluster; clear errors for bad options."""

import json
import subprocess
import sys

import pytest

from irldc_core.experiments import STUDIES
from irldc_core.experiments.cli import main
from irldc_core.experiments.execution import open_executor, read_csv, run_studies, write_csv


# The plumbing tests leave out the active arms (the slowest; test_active.py and test_studies.py run them).
EXPLORATION_ARMS = ["IRLDC, probabilistic", "IRLDC, random"]
ERROR_ARMS = ["IRLDC, ε = 0.1", "IRLDC, ε = 0.3"]


@pytest.fixture(scope="module")
def pools():
    """One local pool of 1 worker and one of 2 for the module's run_studies tests. A spawned worker's start
    (imports, the compiled kernels) cost more than most of their runs; a warm worker must give the same rows
    as a fresh one, which the Dask check compares."""
    with open_executor(1) as one, open_executor(2) as two:
        yield {1: one, 2: two}


def _csv(tmp_path, name, executor, seed=5, study="compare-b2", methods=None, budget=20):
    rows = run_studies([STUDIES[study]], reps=2, seed=seed, executor=executor, max_budget=budget, methods=methods,
                       show_progress=False)[study]
    return write_csv(tmp_path / name, rows).read_bytes()


def test_the_same_seed_gives_the_same_csv_on_the_local_pool_and_on_a_dask_cluster(tmp_path, pools):
    distributed = pytest.importorskip("distributed")
    local = _csv(tmp_path, "local.csv", pools[2])
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        with open_executor(scheduler=cluster.scheduler_address) as executor:
            dask = _csv(tmp_path, "dask.csv", executor)
    assert local == dask
    # header + (methods × reps) × budgets
    assert local.count(b"\n") == 1 + len(STUDIES["compare-b2"].tasks(2, 5, 20)) * 3


def test_each_study_is_handed_over_as_soon_as_its_last_repetition_is_in(tmp_path, pools):
    """What `irldc-experiment all` writes per study, so a stopped long run keeps what it finished."""
    seen = []
    rows = run_studies([STUDIES["exploration"], STUDIES["feedback-error"]], reps=2, seed=1, executor=pools[2],
                       max_budget=10, methods=EXPLORATION_ARMS + ERROR_ARMS, show_progress=False,
                       on_study_done=lambda study, r: seen.append((study.name, r)))
    assert sorted(name for name, _ in seen) == ["exploration", "feedback-error"]
    for name, r in seen:
        assert r == rows[name] and len(r) == 2 * 2 * 2     # arms × repetitions × budgets (0, 10)
        assert {row.method for row in r} == set(EXPLORATION_ARMS if name == "exploration" else ERROR_ARMS)


def test_a_different_seed_gives_different_results(tmp_path, pools):
    assert (_csv(tmp_path, "a.csv", pools[1], seed=1, study="exploration", methods=EXPLORATION_ARMS)
            != _csv(tmp_path, "b.csv", pools[1], seed=2, study="exploration", methods=EXPLORATION_ARMS))


def test_the_result_does_not_depend_on_the_number_of_workers(tmp_path, pools):
    a = _csv(tmp_path, "one.csv", pools[1], study="feedback-error", methods=ERROR_ARMS, budget=10)
    b = _csv(tmp_path, "two.csv", pools[2], study="feedback-error", methods=ERROR_ARMS, budget=10)
    assert a == b and a.count(b"\n") == 1 + 2 * 2 * 2       # header + arms × repetitions × budgets (0, 10)


@pytest.mark.parametrize("address", ["tcp://127.0.0.1:9", "nonsense"])   # nothing listening; no port at all
def test_an_unreachable_scheduler_is_a_message_and_exit_2_without_traceback(address):
    # The program's own process (a Dask client left half-made stays in it), told to give up after 1 s instead of
    # its 10 s: Dask retries a refused connection until then, and the message is the same.
    proc = subprocess.run([sys.executable, "-c", "import functools, sys; import irldc_core.experiments.cli as cli; "
                           "cli.open_executor = functools.partial(cli.open_executor, connect_timeout=1); "
                           "sys.exit(cli.main(['compare-b2', '--reps', '1', '--scheduler', sys.argv[2], "
                           "'--no-progress', '--out', sys.argv[1]]))", "/tmp/irldc-exp-unused", address],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert f"cannot reach the Dask scheduler at '{address}'" in proc.stderr
    assert "Traceback" not in proc.stderr


@pytest.mark.parametrize("args, message", [
    (["compare-a5", "--reps", "0"], "--reps must be ≥ 1"),
    (["compare-a5", "--jobs", "0"], "--jobs must be ≥ 1"),
    (["compare-a5", "--max-budget", "-1"], "--max-budget must be ≥ 0"),
    (["exploration", "--method", "IRLDC, bogus"],
     "--method 'IRLDC, bogus': not an arm of exploration (its arms: 'IRLDC, probabilistic', "),
    (["highway", "--method", "IRLDC"], "--method: highway runs all its arms in one task"),
])
def test_bad_options_are_rejected_with_a_message(args, message, capsys, tmp_path):
    assert main(args + ["--out", str(tmp_path)]) == 2
    assert message in capsys.readouterr().err


def test_an_unknown_study_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["fig-99"])
    assert exc.value.code == 2
    assert "invalid choice" in capsys.readouterr().err


def test_the_cli_writes_every_output_of_a_study(tmp_path, capsys):
    assert main(["feedback-only", "--reps", "1", "--max-budget", "10", "--no-progress", "--out", str(tmp_path)]) == 0
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == ["feedback-only.csv", "feedback-only.json", "feedback-only.pdf", "feedback-only.png"]
    summary = json.loads((tmp_path / "feedback-only.json").read_text())
    assert summary["methods"]["IRLDC"]["kind"] == "irldc" and "methods_run" not in summary    # the run's meta adds
    assert "findings" in summary                                                               # beside, never over
    assert "repetitions in" in capsys.readouterr().out
    assert main(["report", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "### Fig. 7: learning from critiques alone (point C)" in out and "| IRLDC |" in out


def test_method_runs_only_the_arms_named(tmp_path, capsys):
    assert main(["exploration", "--method", "IRLDC, random", "--method", "IRLDC, greedy", "--reps", "1",
                 "--max-budget", "10", "--no-progress", "--out", str(tmp_path)]) == 0
    methods = {r.method for r in read_csv(tmp_path / "exploration.csv")}
    assert methods == {"IRLDC, random", "IRLDC, greedy"}
    summary = json.loads((tmp_path / "exploration.json").read_text())
    assert summary["methods_run"] == ["IRLDC, random", "IRLDC, greedy"]
    assert summary["methods"]["IRLDC, random"]["exploration"] == "random"      # the arms' options stay
    # a second run of some arms into the same folder would replace the first: refused
    assert main(["exploration", "--method", "IRLDC, random", "--reps", "1", "--max-budget", "10",
                 "--no-progress", "--out", str(tmp_path)]) == 2
    assert "exploration.csv exists (an earlier run); choose another --out" in capsys.readouterr().err


def test_a_run_with_other_settings_never_replaces_an_earlier_one(tmp_path, capsys):
    """A quick try (fewer repetitions, another seed or --max-budget) into the folder of a long run is refused,
    its files kept; the same settings again are a re-run, which replaces its own."""
    quick = ["feedback-only", "--max-budget", "0", "--no-progress", "--out", str(tmp_path)]
    assert main(quick + ["--reps", "2"]) == 0
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    for other, said in ((["--reps", "1"], "reps 2"), (["--reps", "2", "--seed", "5"], "seed 0")):
        assert main(quick + other) == 2
        err = capsys.readouterr().err
        assert (f"--out: {tmp_path / 'feedback-only.json'} holds a run with other settings ({said}); this run would "
                "replace it: choose another --out") in err and len(err.strip().splitlines()) == 1
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before
    assert main(quick + ["--reps", "2"]) == 0                  # a re-run
    (tmp_path / "feedback-only.json").write_text("[1, 2]")
    assert main(quick + ["--reps", "2"]) == 2
    assert "is not a summary this program wrote" in capsys.readouterr().err


def test_run_studies_refuses_an_arm_of_none_of_its_studies(pools):
    with pytest.raises(ValueError, match="'IRLDC, bogus' is an arm of none of exploration"):
        run_studies([STUDIES["exploration"]], reps=1, seed=0, executor=pools[1], max_budget=10,
                    methods=["IRLDC, bogus"], show_progress=False)


def test_a_run_of_some_arms_says_which_claims_it_cannot_summarise(tmp_path, capsys):
    # feedback-only's eq. 15 finding compares IRLDC with the MLIRL arm, which this run leaves out
    assert main(["feedback-only", "--method", "IRLDC", "--reps", "1", "--max-budget", "10", "--no-progress",
                 "--out", str(tmp_path)]) == 0
    summary = json.loads((tmp_path / "feedback-only.json").read_text())
    assert "findings" not in summary
    assert summary["findings_skipped"].startswith(
        "the claims need an arm this run left out (no curve for 'MLIRL + extra optimal demos'; left out: ")
    assert main(["report", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "| IRLDC |" in out and "Only these arms were run: IRLDC. Not summarised: the claims need an arm" in out


@pytest.mark.parametrize("args, message", [
    (["report", "--out", "/nonexistent/run"], "report: /nonexistent/run: no such folder"),
    (["report", "fig-99"], "report: unknown study 'fig-99'"),
])
def test_report_errors_are_one_line(args, message, capsys):
    assert main(args) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_the_unknown_error_study_runs_from_the_cli_with_both_arms_at_every_error(tmp_path, capsys):
    """``irldc-experiment unknown-error`` (issue 28) on one repetition and 10 critiques: both arms at every true ε,
    the default learner estimating ε and the oracle told it; its findings pair them per ε."""
    from irldc_core.experiments.paper import UNKNOWN_ERRORS
    assert main(["unknown-error", "--reps", "1", "--max-budget", "10", "--no-progress", "--out", str(tmp_path)]) == 0
    summary = json.loads((tmp_path / "unknown-error.json").read_text())
    methods = summary["methods"]
    assert len(methods) == 2 * len(UNKNOWN_ERRORS)
    estimated = {m["epsilon"] for name, m in methods.items() if name.startswith("IRLDC, ε estimated")}
    known = {m["epsilon"] for name, m in methods.items() if m.get("epsilon_mode") == "known"}
    assert estimated == known == set(UNKNOWN_ERRORS)
    assert all("epsilon_mode" not in m for name, m in methods.items() if name.startswith("IRLDC, ε estimated"))
    assert set(summary["findings"]["by_error"]) == {f"{e:g}" for e in UNKNOWN_ERRORS}
    rows = read_csv(tmp_path / "unknown-error.csv")
    assert {r.critiques for r in rows} == {0, 10} and len({r.method for r in rows}) == 2 * len(UNKNOWN_ERRORS)
    assert "unknown-error" not in [s.name for s in STUDIES.values() if s.in_all]     # not part of `all`


def test_the_unknown_error_oracle_replays_the_default_learners_streams():
    """Paired arms (issue 28): at each true ε the oracle's repetition has the default learner's interaction stream
    (teacher answers, exploration, fit seeds; option "stream"), while every other study keys it by the arm's label."""
    from irldc_core.experiments.grid import interaction_seed
    from irldc_core.experiments.paper import ESTIMATED, KNOWN, error_label
    tasks = {(t.method, t.repetition): t for t in STUDIES["unknown-error"].tasks(2, 0, 10)}

    def stream(method, rep):
        return tuple(interaction_seed(tasks[(method, rep)]).generate_state(4))

    for e in (0.0, 0.2):
        for rep in (0, 1):
            assert stream(error_label(ESTIMATED, e), rep) == stream(error_label(KNOWN, e), rep)
    assert stream(error_label(KNOWN, 0.1), 0) != stream(error_label(KNOWN, 0.2), 0)
    a5 = STUDIES["compare-a5"].tasks(1, 0, 10)
    assert len({tuple(interaction_seed(t).generate_state(2)) for t in a5}) == len(a5)
