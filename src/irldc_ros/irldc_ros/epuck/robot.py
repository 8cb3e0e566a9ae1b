"""The e-puck's dimensions and speed limits: what the simulation builds and what a command may ask.

Plain constants, no pybullet: the tracker and the range checks
(:mod:`irldc_ros.epuck.inputs`) read them without loading the physics engine.
"""

WHEEL_RADIUS = 0.0205        # m
WHEEL_SEPARATION = 0.053     # m
TOP_SPEED = 0.13             # m/s at the wheel rim (1000 steps/s of the stepper motors)
TOP_TURN = 2.0 * TOP_SPEED / WHEEL_SEPARATION   # rad/s (4.9): the wheels at top speed in opposite directions
MARKER_HEIGHT = 0.051        # m, top surface of the top-plate markers (urdf/epuck.urdf)
# The top plate's markers (urdf/epuck.urdf): a yellow disc over the point midway between the wheels and a
# smaller magenta disc ahead of it, both at MARKER_HEIGHT.
CENTRE_MARKER_RADIUS = 0.016   # m
FRONT_MARKER_RADIUS = 0.009    # m
FRONT_MARKER_OFFSET = 0.022    # m ahead of the centre marker
