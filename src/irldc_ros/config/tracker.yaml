# ros2 run irldc_ros tracker --ros-args --params-file config/tracker.yaml
tracker:
  ros__parameters:
    use_sim_time: true
    domain_file: arena_a          # the arena's size and cells come from here; the rest from the image
    marker_height: 0.051          # m, top-plate markers above the floor
    recalibrate_every: 300        # frames
    recalibrate_drift: 1.0        # px the corners may move at a re-calibration before "the camera moved"
    retry_every: 15               # frames between attempts while the image cannot be calibrated
    image_topic: overhead_camera/image_raw             # a webcam: e.g. /image_raw (usb_cam, v4l2_camera)
    camera_info_topic: overhead_camera/camera_info
    transport: auto               # auto (raw or image_topic/compressed, the first to speak), raw, compressed
