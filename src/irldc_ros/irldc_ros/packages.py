"""Where the workspace's installed parts are: irldc_ros's config folder, a package's executables,
the §7 models shipped in ``epuck_sim/models``.

The library (irldc_core) never imports this module; it finds a shipped model by path
(:mod:`irldc_core.domains.shipped_models`), which is re-exported here for the ROS programs.
"""

from __future__ import annotations

import os
from pathlib import Path

from ament_index_python.packages import PackageNotFoundError, get_package_prefix, get_package_share_directory

from irldc_core.domains.shipped_models import shipped_model

__all__ = ["config_dir", "executable", "shipped_model"]

INSTALL_HINT = "run ./project setup (colcon build)"


def config_dir():
    """irldc_ros's ``config`` folder: the installed share copy, else the source tree's."""
    try:
        path = Path(get_package_share_directory("irldc_ros")) / "config"
        if path.is_dir():
            return path
    except PackageNotFoundError:
        pass
    return Path(__file__).resolve().parents[1] / "config"


def executable(name, package="irldc_ros"):
    """The built executable ``name`` of ``package``; FileNotFoundError saying how to build it."""
    try:
        prefix = get_package_prefix(package)
    except PackageNotFoundError:
        raise FileNotFoundError(f"package {package} is not installed: {INSTALL_HINT}") from None
    path = Path(prefix) / "lib" / package / name
    if not os.access(path, os.X_OK):
        raise FileNotFoundError(f"no executable {path}: {INSTALL_HINT}")
    return path
