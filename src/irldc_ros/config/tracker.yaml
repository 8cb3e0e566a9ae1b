# ros2 run irldc_ros tracker --ros-args --params-file config/tracker.yaml
tracker:
  ros__parameters:
    use_sim_time: true
    domain_file: arena_a          # the arena's size comes from here; the rest from the image
    marker_height: 0.051          # m, top-plate markers above the floor
    recalibrate_every: 300        # frames
