"""The e-puck's parts that a real arena needs, without the simulator: its dimensions
(:mod:`.robot`), the range checks of its inputs (:mod:`.inputs`), the closed-loop motion
primitives and the learner's body (:mod:`.primitives`, :mod:`.arena_body`), the OpenCV
overhead-camera tracker and its node (:mod:`.tracking`, :mod:`.tracker_node`) and the
session's figures (:mod:`.figures`).

Nothing here imports pybullet or ``epuck_sim``: ``epuck_sim`` (the pybullet stand-in for
the robot and its camera) builds on this package, never the other way round.
"""
