"""The robot of an arena ``irldc-session``: which package each robot node comes from.

``sim`` is the pybullet stand-in (``epuck_sim``), started by name only when the session
simulates the robot; the ``tracker`` (and the arena body the learner drives) are irldc_ros's
own, so a session on a real e-puck and webcam never imports pybullet.
"""

from __future__ import annotations

SIM_PACKAGE = "epuck_sim"
ROBOT_PACKAGES = {"sim": SIM_PACKAGE, "tracker": "irldc_ros", "collect_transitions": SIM_PACKAGE}
