# Parameters of the learner node (irldc_ros/learner.py). `/**/` matches any namespace.
/**/learner:
  ros__parameters:
    domain_file: grid_10x10        # domain YAML file, or the name of a shipped domain
    domain_mode: grid              # body: grid steps a grid domain itself; epuck drives the e-puck in an arena
    mode: pause                    # mode until irldc/mode says otherwise
    exploration: probabilistic     # probabilistic | greedy | random (ALGORITHM.md §6)
    critique_window: 2.0           # seconds to wait for a critique after each decision
    advance_on_critique: true      # end the window as soon as the critique arrives
    critique_grace: 1.0            # seconds after the window that a critique naming its step is still taken
    step_period: 0.5               # minimum seconds between two decisions
    follow_fits: false             # after every record, wait for the estimator's fit of it (entering learn: always)
    wait_for_estimator: true       # keep records (refuse demonstrations) until irldc/policy's publisher reads them
    episode_length: 50             # steps before an episode restarts (also at the goal)
    seed: -1                       # -1: a fresh random seed
    first_step: 0                  # step id of the first decision
    respawn_service: ""            # epuck: Trigger putting the robot on a start state per episode (sim/respawn)
    tick: 0.01                     # seconds between polls of the body and the window
