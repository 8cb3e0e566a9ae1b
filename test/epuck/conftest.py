"""Fixtures for the e-puck tests: a pybullet arena and its camera calibration."""

import pytest

from irldc_core import ArenaWorld


@pytest.fixture(scope="module")
def arena_sim():
    from epuck_sim.simulation import ArenaSim
    sim = ArenaSim(ArenaWorld("arena_a"), pose=(0.06, 0.06, 0.0), wheel_slip=0.0, seed=0)
    yield sim
    sim.close()


@pytest.fixture(scope="module")
def calibration(arena_sim):
    from irldc_ros.epuck import tracking
    w = arena_sim.world
    return tracking.calibrate(arena_sim.render(), arena_sim.camera.K, (w.width, w.height))
