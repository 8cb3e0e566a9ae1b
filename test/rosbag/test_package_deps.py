"""Every runtime import of a package is declared in its package.xml (with its rosdep key) and in
the user's guide's own-Jazzy install line (docs/GUIDE.md); nothing is declared that the package does not import.

``rosdep install --from-paths src`` installs exactly what the package.xml files declare, so an
import without a declaration works here (the venv has everything) and fails on a Jazzy machine.
"""

import ast
import re
import sys
from pathlib import Path

import pytest
from catkin_pkg.package import parse_package

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("irldc_core", "irldc_ros_base", "irldc_ros", "epuck_sim")

# Python modules that are not ROS packages → their rosdep keys (checked in the rosdistro database:
# rosdep/python.yaml). A module not listed here is taken to be a ROS package of that name.
ROSDEP_KEYS = {
    "numpy": "python3-numpy",
    "scipy": "python3-scipy",
    "yaml": "python3-yaml",
    "matplotlib": "python3-matplotlib",
    "tqdm": "python3-tqdm",
    "numba": "python3-numba",
    "cv2": "python3-opencv",
    "tornado": "python3-tornado",
    "pybullet": "python3-pybullet-pip",
    "rosbags": "python3-rosbags-pip",
    # rosbags' own requirements (its METADATA): installed with it, no rosdep keys of their own
    "lz4": "python3-rosbags-pip",
    "backports": "python3-rosbags-pip",          # backports.zstd, before Python 3.14
    "compression": "python3-rosbags-pip",        # compression.zstd: the standard library from Python 3.14
    # Foxglove's MCAP reader and writer: no key in the rosdistro database (projects register this one themselves)
    "mcap": "python3-mcap-pip",
}
PIP_NAMES = {"python3-pybullet-pip": "pybullet", "python3-rosbags-pip": "rosbags", "python3-mcap-pip": "mcap"}

# Imported, deliberately not declared: (package, module) → why.
UNDECLARED = {
    ("irldc_core", "distributed"): "only for irldc-experiment --scheduler (a Dask cluster); no rosdep key",
}


def manifest(name):
    return parse_package(str(ROOT / "src" / name / "package.xml"))


def imports(name):
    """{top-level module: [files importing it]} of a package's installed Python (modules, launch files)."""
    base = ROOT / "src" / name
    files = sorted(base.joinpath(name).rglob("*.py")) + sorted(base.glob("launch/*.py"))
    found = {}
    for path in files:
        for node in ast.walk(ast.parse(path.read_text("utf8"), str(path))):
            if isinstance(node, ast.Import):
                modules = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                modules = [node.module]
            else:
                continue
            for module in modules:
                top = module.split(".")[0]
                if top not in sys.stdlib_module_names and top != name:
                    found.setdefault(top, []).append(str(path.relative_to(ROOT)))
    return found


def declared(pkg):
    return {d.name for d in pkg.exec_depends}        # <depend> is counted among them by catkin_pkg


@pytest.mark.parametrize("name", PACKAGES)
def test_the_package_xml_is_valid_format_3(name):
    pkg = manifest(name)
    pkg.validate()
    assert pkg.package_format == 3 and pkg.name == name


@pytest.mark.parametrize("name", PACKAGES)
def test_every_runtime_import_is_declared_and_every_declaration_imported(name):
    found = imports(name)
    needed = {ROSDEP_KEYS.get(module, module): files for module, files in found.items()
              if (name, module) not in UNDECLARED}
    have = declared(manifest(name))
    missing = [f"{key} (for {files[0]})" for key, files in sorted(needed.items()) if key not in have]
    assert not missing, (f"src/{name}/package.xml lacks <exec_depend> for: {', '.join(missing)} (a Python "
                         "module that is no ROS package: its rosdep key in ROSDEP_KEYS here, too)")
    unused = sorted(have - set(needed))
    assert not unused, f"src/{name}/package.xml declares what it never imports: {', '.join(unused)}"


GUIDE = ROOT / "docs" / "GUIDE.md"        # the user's guide, linked from README.md


def test_the_guide_own_jazzy_line_names_every_third_party_dependency():
    text = GUIDE.read_text("utf8")
    found = re.search(r"^(#+) With your own ROS 2 Jazzy\n", text, re.M)
    assert found, "docs/GUIDE.md has no section 'With your own ROS 2 Jazzy'"
    end = re.compile(rf"^#{{1,{len(found.group(1))}}} ", re.M).search(text, found.end())      # the next at its level
    section = text[found.end():end.start() if end else len(text)]
    words = set(re.findall(r"[\w.-]+", section))
    keys = {k for name in PACKAGES for k in declared(manifest(name)) if k.startswith("python3-")}
    absent = sorted(k for k in keys if PIP_NAMES.get(k, k) not in words)
    assert not absent, f"docs/GUIDE.md, 'With your own ROS 2 Jazzy': not named: {', '.join(absent)}"
    assert "rosdep install --from-paths src" in section
