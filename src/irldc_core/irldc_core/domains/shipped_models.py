"""The §7 transition models shipped with the workspace (``epuck_sim/models``, ALGORITHM.md §7).

A model made by ``collect_transitions`` for a shipped arena is ``<arena>_transitions.npz``:
``epuck_sim``'s share data in an install (``<prefix>/share/epuck_sim/models``, a prefix of
``$AMENT_PREFIX_PATH``, where ``ament_index`` would find it) and ``src/epuck_sim/models`` in the
source tree. It is found by its path, so the library never imports a ROS package to find it;
:func:`irldc_core.domains.arena.load_transition_model` reads it.
"""

from __future__ import annotations

import os
from pathlib import Path

PACKAGE = "epuck_sim"
FOLDER = "models"


def model_folders():
    """Where shipped models are looked for, in order: each installed share folder, then the source tree."""
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    return [Path(p) / "share" / PACKAGE / FOLDER for p in prefixes] + [
        Path(__file__).resolve().parents[3] / PACKAGE / FOLDER]


def shipped_model(world):
    """The §7 model shipped for this arena (``<world.name>_transitions.npz``), or None."""
    for folder in model_folders():
        path = folder / f"{world.name}_transitions.npz"
        if path.is_file():
            return path
    return None
