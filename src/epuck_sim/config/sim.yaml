# ros2 run epuck_sim sim --ros-args --params-file config/sim.yaml
sim:
  ros__parameters:
    domain_file: arena_a          # or arena_b, or a path to an arena YAML
    start: [0, 0, 0]              # [row, col, heading]; [-1, -1, -1] samples the domain's start states
    seed: 0
    physics_rate: 240.0           # Hz
    tick: 0.016666666666666666    # s of simulated time per step of the node (clock, odom, ground truth)
    camera_rate: 30.0             # Hz of simulated time
    image_width: 640
    image_height: 480
    camera_fov: 46.0              # degrees, vertical
    camera_height: 1.0            # m
    wheel_slip: 0.05              # relative wheel-speed noise odometry does not see
    slip_time: 0.5                # s
    real_time_factor: 1.0         # 0 = as fast as possible
    cmd_vel_timeout: 1.0          # s without cmd_vel before the wheels stop
    camera_covered: false
