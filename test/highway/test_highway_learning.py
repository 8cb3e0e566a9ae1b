"""Both highway styles are learned from the simulated teacher (paper §5.2, Table 3).

Demonstrations perceived with 30 % error, negative critiques only, scored
against the paper's proxy (MLIRL on the teacher's optimal demonstrations) and
against the style's designed θ. Fixed seeds; the thresholds are the issue's.
"""

import numpy as np
import pytest

from irldc_core.experiments import STUDIES
from irldc_core.experiments import highway as study
from irldc_core.framework import IRLDCLearner, run_teaching
from irldc_core.teachers import SimulatedTeacher
from figure_checks import assert_figure
from style_checks import HIGHWAY_LIMIT, assert_style_learned

LEARNED = 0.9


def final_scores(rows, budget):
    by_method = {r.method: r.normalised for r in rows if r.critiques == budget}
    return by_method[study.IRLDC], by_method[study.DESIGNED]


@pytest.mark.parametrize("style", study.STYLES)
@pytest.mark.parametrize("repetition", [0, 2])
def test_style_is_learned_from_sparse_misperceived_demos_and_negative_critiques(style, repetition, monkeypatch):
    # 20 optimal steps perceived with 30 % error, then 30 "bad" critiques (repetitions of the
    # study's seed 0, so these are rows of docs/RESULTS.md's Table 3).
    runs = []

    def keep_run(*args, **kwargs):            # the study's own teaching loop, its run kept for its θ
        runs.append(run_teaching(*args, **kwargs))
        return runs[-1]

    monkeypatch.setattr(study, "run_teaching", keep_run)
    task = study.HighwayTask(style, "D20", repetition=repetition, seed=0, budgets=(0, 30))
    vs_proxy, vs_designed = final_scores(study.run_highway_task(task), 30)
    assert vs_proxy >= LEARNED and vs_designed >= LEARNED
    run, = runs
    assert run.records[-1].critiques == 30
    # "Avoid (or seek) collisions" alone scores 0.98–0.995: the lanes and speeds must be learned too.
    assert_style_learned(run.records[-1].theta, study.style_context("highway", style).world.feature_names, style,
                         data_limit=HIGHWAY_LIMIT)


@pytest.mark.parametrize("style", study.STYLES)
def test_proxy_reward_from_optimal_demos_scores_as_the_designed_style(style):
    task = study.HighwayTask(style, "optimal", repetition=0, seed=0, budgets=(0,))
    rows = study.run_highway_task(task)
    assert rows[0].method == study.REFERENCE and rows[0].normalised >= 0.98
    ctx = study.style_context("highway", style)
    assert_style_learned(study.proxy_theta(ctx, task), ctx.world.feature_names, style, what="the proxy θ")


def test_the_simulated_highway_teacher_only_says_bad_and_only_to_non_optimal_decisions():
    ctx = study.style_context("highway", "style1")
    teacher = SimulatedTeacher(ctx.optimal, 0.0, negative_only=True, rng=0)
    run = run_teaching(ctx.world, IRLDCLearner(ctx.world.mdp), teacher, None, budget=20, batch=10, rng=0)
    assert len(run.critiques) == 20
    assert np.all(run.critiques[:, 2] == -1)
    assert not ctx.optimal[run.critiques[:, 0], run.critiques[:, 1]].any()


def test_demonstrations_are_perceived_with_thirty_percent_error():
    ctx = study.style_context("highway", "style1")
    task = study.HighwayTask("style1", "D100", repetition=0, seed=0, budgets=(0,), perception_error=0.3)
    seen = study.perceived_demos(ctx, task)
    exact = study.perceived_demos(ctx, task._replace(perception_error=0.0))
    assert len(seen) == 100 and np.all(ctx.optimal[exact[:, 0], exact[:, 1]])
    assert np.array_equal(seen[:, 0], exact[:, 0])
    assert 0.15 <= np.mean(seen[:, 1] != exact[:, 1]) <= 0.45


def test_highway_study_is_registered_for_irldc_experiment():
    s = STUDIES["highway"]
    assert s.figure == "Table 3" and s.run is study.run_highway_task
    tasks = s.tasks(5, 0, None)
    assert len(tasks) == 2 * 5 * (1 + len(study.DEMO_SETS) + len(study.CONTRAST_SETS))
    assert {t.style for t in tasks} == {"style1", "style2"} and max(tasks[1].budgets) == 200


def test_study_outputs_table3_rows_and_figures_from_its_rows(tmp_path):
    tasks = [study.HighwayTask("style2", "optimal", 0, 0, (0,)),
             study.HighwayTask("style2", "D20", 0, 0, (0, 10, 25)),
             study.HighwayTask("style2", "D20", 0, 0, (0, 10, 25), negative_only=False)]
    rows = [row for task in tasks for row in study.run_highway_task(task)]
    summary = study.summarise(rows)
    table = summary["table3"]
    assert [(e["method"], e["critiques"]) for e in table] == [
        (study.REFERENCE, 0), (study.IRLDC, 0), (study.IRLDC, 25), (study.BOTH_SIGNS, 0), (study.BOTH_SIGNS, 25)]
    assert table[1]["proxy_mean"] == table[3]["proxy_mean"]          # one stage 1 for both arms
    lines = study.markdown_table(summary)
    assert len(lines) == 2 + len(table) and "| style2 | D20: 20 steps at 100 % | bad only | 25 |" in lines[4]
    paths = study.plot(rows, summary, tmp_path)
    assert {p.name for p in paths} == {"highway_style2.png", "highway_style2.pdf", "highway_table3.md"}
    for p in paths:
        if p.suffix == ".md":
            assert p.read_text().splitlines() == lines          # the table, as markdown_table gives it
        else:
            assert_figure(p)
