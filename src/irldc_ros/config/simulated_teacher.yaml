# Parameters of the simulated teacher node (irldc_ros/simulated_teacher.py).
/**/simulated_teacher:
  ros__parameters:
    domain_file: grid_10x10        # needs true_theta
    point: ""                      # A1..A8, B1..B10 or C; overrides the next two when set
    demo_steps: 100                # demonstration steps
    demo_optimality: 0.6           # optimality degree of the demonstrations
    demo_model: habitual           # habitual | random (ALGORITHM.md §11)
    epsilon: 0.0                   # true feedback error: probability a critique is flipped
    negative_only: false           # give only negative critiques
    p_critique: 1.0                # probability of critiquing a decision
    satisfied_score: 0.98          # normalised score at which the teacher is satisfied
    critique_budget: 300           # critiques before it stops
    seed: -1
    transition_model: ""           # the estimator's §7 model, for the optimal actions and the score
    start_delay: 1.0               # seconds between seeing the learner and starting
    # a person's answers (irldc_core/person.py): reaction_time 0 and no pauses answer every decision at once
    reaction_time: 0.0             # median seconds from a decision's receipt to its critique (log-normal)
    reaction_spread: 0.5           # σ of the logarithm of the reaction time
    slip: 0.0                      # probability of the wrong key (the value flipped, beside epsilon); below 1
    pause_probability: 0.0         # probability that a decision starts a pause (nothing answered in it)
    pause_seconds: 10.0            # mean length of a pause, seconds (exponential)
