# Overrides for headless sessions with the simulated teacher (irldc-session):
# no person is watching, so the learner need not wait long for critiques. The window
# only costs time when no critique comes (the learner moves on as soon as one arrives),
# so it is generous enough that a loaded machine's DDS latency never drops one.
# The simulated teacher answers far faster than the estimator fits, so the learner acts each
# batch on the fit of the batches before it (ALGORITHM.md §6): follow_fits waits after every record
# for the estimator's word that it took it and, if it fitted, for that fit's policy. The teacher judges every
# estimate it receives, so the estimator publishes each update's final θ only (no warm answer
# that a restart would replace after the teacher was satisfied by it).
/**/learner:
  ros__parameters:
    critique_window: 1.0
    step_period: 0.02
    follow_fits: true
/**/reward_estimator:
  ros__parameters:
    publish_warm: false
