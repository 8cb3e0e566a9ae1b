"""Domain files and the grid world's numbering (ARCHITECTURE.md)."""

import numpy as np
import pytest
import yaml

from irldc_core import DomainError, GridWorld, load_domain
from irldc_core.domains.spec import builtin_domain_path


def test_shipped_grid_numbering_and_layout():
    g = GridWorld()
    assert (g.rows, g.cols, g.n_states, g.n_actions) == (10, 10, 100, 5)
    assert g.state(9, 9) == 99 and g.row_col(23) == (2, 3)
    assert g.feature_names[g.cell_feature[g.state(9, 9)]] == "goal"     # top-right '*'
    assert g.feature_names[g.cell_feature[g.state(0, 4)]] == "obstacle"  # bottom line "....xx.g.."
    assert g.is_terminal(99) and not g.is_terminal(0)


def test_grid_moves_follow_the_action_numbering():
    g = GridWorld(failure=0.0)
    s = g.state(4, 4)
    nxt = [g.step(s, a, np.random.default_rng(0)) for a in range(5)]
    assert nxt == [g.state(5, 4), g.state(3, 4), g.state(4, 3), g.state(4, 5), s]
    assert g.step(g.state(0, 0), 1, np.random.default_rng(0)) == g.state(0, 0)   # wall: stay


def test_failure_spreads_a_tenth_over_the_four_moves():
    g = GridWorld()
    T = g.mdp.dense_transitions()
    s = g.state(4, 4)
    assert T[s, 0, g.state(5, 4)] == pytest.approx(0.9 + 0.025)
    assert T[s, 0, g.state(3, 4)] == pytest.approx(0.025)
    assert T[99].sum(axis=1) == pytest.approx(np.ones(5)) and T[99, :, 99] == pytest.approx(np.ones(5))


def write(tmp_path, **changes):
    data = yaml.safe_load(builtin_domain_path("grid_10x10").read_text())
    data.update(changes)
    for key, val in list(data.items()):
        if val is None:
            del data[key]
    path = tmp_path / "d.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.mark.parametrize("changes, field, problem", [
    ({"kind": "maze"}, "kind", "expected one of"),
    ({"rows": 9}, "cells", "has 10 lines, rows is 9"),
    ({"rows": None}, "rows", "missing"),
    ({"cells": ["." * 10] * 9 + ["." * 9]}, "cells", "line 10 \\(row 0\\) must be a string of 10"),
    ({"cells": ["." * 10] * 9 + ["." * 9 + "?"]}, "cells", "unknown symbol '\\?'"),
    ({"true_theta": {"lava": 1.0}}, "true_theta", "'lava' is not a feature"),
    ({"gamma": 1.5}, "gamma", "must be in"),
    ({"start": [[0, 12]]}, "start", "outside the 10x10 map"),
    ({"actions": ["up", "down"]}, "actions", "numbering contract"),
    ({"legend": {"..": "ground"}}, "legend", "not a single character"),
])
def test_bad_domain_files_name_file_and_field(tmp_path, changes, field, problem):
    path = write(tmp_path, **changes)
    with pytest.raises(DomainError, match=problem) as err:
        load_domain(path)
    assert err.value.field == field and str(path) in str(err.value)


def test_unreadable_and_invalid_yaml(tmp_path):
    with pytest.raises(DomainError, match="cannot read"):
        load_domain(tmp_path / "missing.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("rows: [1, 2\n")
    with pytest.raises(DomainError, match="not valid YAML"):
        load_domain(bad)


def test_yaml_is_never_executed(tmp_path):
    bad = tmp_path / "evil.yaml"
    bad.write_text("name: !!python/object/apply:os.system ['echo hi']\n")
    with pytest.raises(DomainError, match="not valid YAML"):
        load_domain(bad)


def test_start_list_gives_a_point_distribution(tmp_path):
    g = GridWorld(load_domain(write(tmp_path, start=[[0, 0], [2, 3]])))
    assert g.mdp.start[0] == 0.5 and g.mdp.start[23] == 0.5


def test_every_kind_is_one_row_of_the_registry_with_a_world_that_describes_and_views_its_states():
    import subprocess
    import sys
    from irldc_core.domains import registry
    assert all(row.name == name == row.format.kind for name, row in registry.KINDS.items())
    for name, row in registry.KINDS.items():
        world = registry.load_world({"grid": "grid_10x10", "arena": "arena_a", "highway": "highway"}[name])
        assert registry.kind(world.spec) is row and isinstance(world, registry.World)
        assert sorted(row.keys.values()) == list(range(world.n_actions)) == sorted(
            set(row.arrows.values()) | {world.n_actions - 1})
        assert world.describe(0, 0).startswith(world.describe(0) + ": ")         # the state, then the action
        assert isinstance(world.view(0), dict) and ("row" in world.view(0)) == row.cells
    # the parser knows no kind's own module: importing the highway first finds no circle
    out = subprocess.run([sys.executable, "-c", "import irldc_core.domains.highway as h; print(h.HighwayWorld().name)"],
                         capture_output=True, text=True)
    assert out.returncode == 0 and out.stdout.strip() == "highway", out.stderr
