"""The e-puck's dimensions and speed limits: what the simulation builds and what a command may ask.

Plain constants, no pybullet: the tracker and the range checks
(:mod:`epuck_sim.inputs`) read them without loading the physics engine.
"""

WHEEL_RADIUS = 0.0205        # m
WHEEL_SEPARATION = 0.053     # m
TOP_SPEED = 0.13             # m/s at the wheel rim (1000 steps/s of the stepper motors)
TOP_TURN = 2.0 * TOP_SPEED / WHEEL_SEPARATION   # rad/s (4.9): the wheels at top speed in opposite directions
MARKER_HEIGHT = 0.051        # m, top surface of the top-plate markers (urdf/epuck.urdf)
