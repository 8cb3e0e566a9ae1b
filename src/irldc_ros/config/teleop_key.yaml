# Parameters of the keyboard teacher (irldc_ros/teleop_key.py).
/**/teleop_key:
  ros__parameters:
    domain_file: grid_10x10        # the learner's domain file (for the words it shows)
