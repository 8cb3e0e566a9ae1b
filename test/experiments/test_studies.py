"""Every study of Table 2 runs end to end on a handful of repetitions and small budgets.

One run of all paper studies (2 repetitions, curves capped at 20 critiques,
2 local workers) feeds every test of this module; each checks one property
of the outputs that holds by construction.
"""

import csv
import dataclasses
import json

import numpy as np
import pytest

from irldc_core import GridWorld, Scorer
from irldc_core.experiments import STUDIES
from irldc_core.experiments.paper import MLIRL_EXTRA, PAPER_STUDIES, FILTERING, IRLDC
from irldc_core.experiments.execution import CSV_FIELDS, open_executor, read_csv, run_studies, write_outputs
from figure_checks import assert_figure

NAMES = [s.name for s in PAPER_STUDIES if s.in_all]
REPS, BUDGET = 2, 20
# Stage 1's 43 points (Fig. 3) took longer than the seven other studies together; these nine keep every
# kind of point — each size, optimal and not, and 100@60 where the A5 comparison starts — so every claim
# of this module is still checked on the study's own code, figure and summary.
STAGE1_POINTS = ("20@20", "20@100", "50@50", "100@60", "100@90", "200@30", "10@100", "40@100", "90@100")
SPECS = {s.name: (dataclasses.replace(s, points=STAGE1_POINTS) if s.name == "stage1" else s) for s in PAPER_STUDIES}
TESTED = {n: SPECS[n].study() for n in NAMES}
# The module's one run of every study (the fixture) is the first test's setup; it took longer than
# pytest.ini's 180 s on this 2-core machine at a load average of 4 (16 Dec).
pytestmark = pytest.mark.timeout(600)


@pytest.fixture(scope="module")
def outputs(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper")
    studies = [TESTED[n] for n in NAMES]
    with open_executor(2) as executor:
        rows = run_studies(studies, reps=REPS, seed=3, executor=executor, max_budget=BUDGET, show_progress=False)
    for s in studies:
        write_outputs(s, rows[s.name], out, {"reps": REPS, "seed": 3})
    return out


def test_every_figure_of_the_paper_has_a_sub_command():
    assert set(NAMES) == {"stage1", "compare-a5", "compare-b2", "nonoptimal", "sparse", "feedback-only",
                          "exploration", "feedback-error"}
    assert all(n in STUDIES for n in NAMES)
    # the registered stage 1 is the tested one at all 43 points of Fig. 3
    assert SPECS["stage1"] == dataclasses.replace(PAPER_STUDIES[0], points=STAGE1_POINTS)
    assert len(STUDIES["stage1"].tasks(REPS, 3, BUDGET)) == 43 * REPS


@pytest.mark.parametrize("name", NAMES)
def test_a_study_writes_a_tidy_csv_a_summary_and_png_and_pdf_figures(outputs, name):
    with open(outputs / f"{name}.csv", newline="") as fh:
        assert tuple(next(csv.reader(fh))) == CSV_FIELDS
    rows = read_csv(outputs / f"{name}.csv")
    tasks = TESTED[name].tasks(REPS, 3, BUDGET)
    assert len({(r.method, r.point, r.repetition) for r in rows}) == len(tasks)
    assert all(r.study == name for r in rows)
    summary = json.loads((outputs / f"{name}.json").read_text())
    assert summary["study"] == name and summary["reps"] == REPS
    for ext in ("png", "pdf"):
        assert_figure(outputs / f"{name}.{ext}")


@pytest.mark.parametrize("name", [n for n in NAMES if n != "stage1"])
def test_every_repetition_is_read_at_the_same_budgets(outputs, name):
    rows = read_csv(outputs / f"{name}.csv")
    per_run = {}
    for r in rows:
        per_run.setdefault((r.method, r.point, r.repetition), []).append(r.critiques + r.extra_pairs)
    assert all(b == [0, 10, 20] for b in per_run.values())


def test_normalised_score_is_the_raw_score_between_random_and_teacher(outputs):
    world = GridWorld()
    base = Scorer(world.mdp, world.true_theta).baselines
    for r in read_csv(outputs / "compare-a5.csv"):
        assert r.score == pytest.approx(base.random + r.normalised * (base.teacher - base.random))


def _by(rows, **where):
    return [r for r in rows if all(getattr(r, k) == v for k, v in where.items())]


def test_methods_that_start_with_mlirl_on_the_same_demonstrations_start_equal(outputs):
    rows = read_csv(outputs / "compare-a5.csv")
    for rep in range(REPS):
        start = {r.method: r.normalised for r in _by(rows, repetition=rep) if r.critiques + r.extra_pairs == 0}
        assert start[IRLDC] == start[MLIRL_EXTRA] == start[FILTERING]


def test_stage1_at_100_steps_60_percent_is_the_start_of_the_a5_comparison(outputs):
    stage1 = read_csv(outputs / "stage1.csv")
    a5 = read_csv(outputs / "compare-a5.csv")
    for rep in range(REPS):
        (s1,) = _by(stage1, point="100@60", repetition=rep)
        (c0,) = _by(a5, method=IRLDC, repetition=rep, critiques=0)
        assert s1.normalised == c0.normalised


def test_without_demonstrations_every_learner_starts_from_theta_zero(outputs):
    world = GridWorld()
    zero = Scorer(world.mdp, world.true_theta).normalised(np.zeros(world.mdp.n_features))
    for name in ("feedback-only", "nonoptimal", "sparse"):
        for r in read_csv(outputs / f"{name}.csv"):
            if r.point == "C" and r.critiques == 0 and r.method == IRLDC:
                assert r.normalised == zero


def test_optimal_demonstrations_start_above_none(outputs):
    rows = read_csv(outputs / "sparse.csv")
    b10 = np.mean([r.normalised for r in _by(rows, point="B10", critiques=0)])
    c = np.mean([r.normalised for r in _by(rows, point="C", critiques=0)])
    assert b10 > 0.9 > c


def test_extra_optimal_pairs_are_counted_as_pairs_not_critiques(outputs):
    rows = _by(read_csv(outputs / "compare-b2.csv"), method=MLIRL_EXTRA)
    assert rows and all(r.critiques == 0 for r in rows) and {r.extra_pairs for r in rows} == {0, 10, 20}


def test_feedback_error_arms_differ_only_in_the_teacher_error(outputs):
    methods = json.loads((outputs / "feedback-error.json").read_text())["methods"]
    # the active arms (issue 15) differ from the probabilistic ones of the same ε only in the exploration
    active = {m.pop("epsilon"): m for m in methods.values() if m.pop("exploration", None) == "active"}
    plain = {m.pop("epsilon"): m for m in methods.values() if "epsilon" in m}
    assert sorted(plain) == [0.0, 0.1, 0.3, 0.5] and sorted(active) == [0.1, 0.3]
    rest = list(plain.values()) + list(active.values())
    assert all(m == rest[0] for m in rest)


def test_report_prints_a_table_per_study_from_the_json_summaries(outputs):
    from irldc_core.experiments.report import report
    text = report(outputs)
    for name in NAMES:
        assert json.loads((outputs / f"{name}.json").read_text())["title"] in text
    a5 = json.loads((outputs / "compare-a5.json").read_text())
    irldc_row = next(line for line in text.splitlines() if line.startswith("| IRLDC |"))
    start = a5["curves"][0]
    assert irldc_row.split(" | ")[1] == f"{start['mean'][0]:.3f} ± {start['std'][0]:.3f}"
    assert "| steps | 20% |" in text          # stage 1 as a size × optimality table


def test_report_on_a_broken_summary_names_the_file(tmp_path):
    from irldc_core.experiments.report import ReportError, report
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(ReportError, match="no study summaries"):
        report(empty)
    (tmp_path / "compare-a5.json").write_text("{not json")
    with pytest.raises(ReportError, match=r"compare-a5\.json: cannot read"):
        report(tmp_path)
