# Parameters of the reward estimator node (irldc_ros/reward_estimator.py).
/**/reward_estimator:
  ros__parameters:
    domain_file: grid_10x10        # must be the learner's domain file
    beta: 5.0                      # Boltzmann inverse temperature β (ALGORITHM.md §2)
    epsilon_mode: estimate         # estimate: the teacher's feedback error ε from the critiques, a slip forgiven; known: ε = epsilon
    epsilon: 0.0                   # the teacher's feedback error ε (§4), used only with epsilon_mode: known
    xi: 0.001                      # ξ of the teacher model (§4)
    demo_weight: 0.25              # a demonstration pair's weight in MLIRLDC against a critiqued step's 1 (1: the paper's)
    batch_mode: steps              # steps | critiques: what a batch counts (§6)
    batch: 10                      # learner steps (or critiques) per MLIRLDC update
    log_dir: ~/.ros/irldc/sessions # one JSON-lines log per session
    resume: true                   # on start, continue this node's latest session in log_dir
    transition_model: ""           # §7 model (.npz from collect_transitions); empty: the nominal model
    frame_id: arena                # frame of irldc/reward_map
    publish_warm: true             # publish the warm fit's θ before the restarts run (false: final θ only)
    gap_wait: 2.0                  # s a record after a gap waits for the missing ones, asked for again
    max_iter: 200                  # optimiser iterations per update
