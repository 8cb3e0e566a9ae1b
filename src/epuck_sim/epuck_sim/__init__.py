"""epuck_sim — a pybullet e-puck in a coloured arena, an overhead camera and an OpenCV tracker."""
