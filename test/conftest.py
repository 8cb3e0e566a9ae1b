"""Shared fixtures. Tests import the packages from the colcon install (symlinked to src/)."""

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
for pkg in ("irldc_core", "irldc_ros", "epuck_sim"):
    path = ROOT / "src" / pkg
    if path.is_dir() and str(path) not in sys.path:
        sys.path.append(str(path))
