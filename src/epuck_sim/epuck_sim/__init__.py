"""epuck_sim — a pybullet e-puck in a coloured arena, its overhead camera (the tracker is :mod:`irldc_ros.epuck`)."""
