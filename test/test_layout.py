"""The shape of the code (issue 30): modules a reader can hold, one dispatch on a domain's kind, packages that
depend only downward. Read from the source tree; nothing is imported.
"""

import ast
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
MODULES = sorted(p for p in SRC.glob("*/*/**/*.py") if "/build/" not in str(p))
MAX_LINES = 400
NODE_LIMITS = {"irldc_ros/irldc_ros/learner.py": 250, "irldc_ros/irldc_ros/reward_estimator.py": 250}
DOMAIN_KINDS = ("grid", "arena", "highway")
REGISTRY = "irldc_core/irldc_core/domains/registry.py"      # the one table of kinds


def rel(path):
    return str(path.relative_to(SRC))


def lines(path):
    return len(path.read_text().splitlines())


def test_no_module_is_over_400_lines():
    over = {rel(p): lines(p) for p in MODULES if lines(p) > MAX_LINES}
    assert not over, f"modules over {MAX_LINES} lines: {over}"


@pytest.mark.parametrize("module, limit", sorted(NODE_LIMITS.items()))
def test_the_nodes_are_thin_adapters(module, limit):
    assert lines(SRC / module) <= limit


def kind_comparisons(path):
    """``(line, text)`` of every comparison of a ``.kind`` attribute or a ``kind`` name with a domain kind."""
    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        if not isinstance(node, ast.Compare):
            continue
        sides = [node.left, *node.comparators]
        named = any(isinstance(s, ast.Attribute) and s.attr == "kind" for s in sides)
        literal = [s.value for s in sides if isinstance(s, ast.Constant)]
        literal += [e.value for s in sides if isinstance(s, (ast.Tuple, ast.List, ast.Set)) for e in s.elts
                    if isinstance(e, ast.Constant)]
        if (named or any(isinstance(s, ast.Name) and s.id == "kind" for s in sides)) and \
                any(v in DOMAIN_KINDS for v in literal):
            found.append((node.lineno, ast.unparse(node)))
    return found


def test_nothing_outside_the_registry_dispatches_on_a_domain_kind():
    """Neither in the nodes nor in irldc_core.domains itself: the parser reads a kind's file by its row's format
    (spec.FileFormat), a world checks its own kind against its format, not a name."""
    found = {f"{rel(p)}:{n}": text for p in MODULES if rel(p) != REGISTRY for n, text in kind_comparisons(p)}
    assert not found, f"dispatch on a domain's kind outside irldc_core.domains.registry: {found}"
    assert any(rel(p).startswith("irldc_core/irldc_core/domains/") for p in MODULES if rel(p) != REGISTRY)


def test_the_kind_check_finds_a_dispatch(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text('if world.spec.kind == "arena":\n    pass\nif kind in ("grid", "x"):\n    pass\n'
                   'if event == "arena":\n    pass\n')
    assert [n for n, _ in kind_comparisons(bad)] == [1, 3]


def depends(package):
    root = ET.parse(SRC / package / "package.xml").getroot()
    return {e.text for e in root if e.tag.endswith("depend")}


def imports(package):
    out = set()
    for p in (SRC / package).rglob("*.py"):
        for node in ast.walk(ast.parse(p.read_text())):
            if isinstance(node, ast.Import):
                out |= {a.name.split(".")[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                out.add(node.module.split(".")[0])
    return out


def test_the_packages_depend_only_downward():
    """irldc_core ← irldc_ros_base ← irldc_ros; the pybullet stand-in (epuck_sim) above irldc_ros, never below."""
    assert not {"irldc_ros", "irldc_ros_base", "epuck_sim", "rclpy"} & imports("irldc_core")
    assert not {"irldc_ros", "epuck_sim"} & (imports("irldc_ros_base") | depends("irldc_ros_base"))
    assert "epuck_sim" not in depends("irldc_ros"), "irldc_ros's package.xml needs epuck_sim"
    assert "epuck_sim" not in imports("irldc_ros"), "irldc_ros imports epuck_sim"
    assert "pybullet" not in imports("irldc_ros")


def test_no_node_reads_diagnostics_as_data():
    pattern = re.compile(r"status_values|DiagnosticArray|parse_diag")
    found = [rel(p) for p in (SRC / "irldc_ros").rglob("*.py") if pattern.search(p.read_text())]
    assert not found, found
