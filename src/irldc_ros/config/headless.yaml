# Overrides for headless sessions with the simulated teacher (irldc-session):
# no person is watching, so the learner need not wait long for critiques. The window
# only costs time when no critique comes (the learner moves on as soon as one arrives),
# so it is generous enough that a loaded machine's DDS latency never drops one.
# The simulated teacher answers far faster than the estimator fits, so the learner acts each
# batch on the fit of the batches before it (ALGORITHM.md §6): sync_batch is the estimator's
# batch (reward_estimator.yaml; irldc-session sets it from --batch). The teacher judges every
# estimate it receives, so the estimator publishes each update's final θ only (no warm answer
# that a restart would replace after the teacher was satisfied by it).
/**/learner:
  ros__parameters:
    critique_window: 1.0
    step_period: 0.02
    policy_timeout: 5.0
    sync_batch: 10
/**/reward_estimator:
  ros__parameters:
    publish_warm: false
