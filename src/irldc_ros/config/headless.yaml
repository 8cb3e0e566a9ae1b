# Overrides for headless sessions with the simulated teacher (irldc-session):
# no person is watching, so the learner need not wait long for critiques. The window
# only costs time when no critique comes (the learner moves on as soon as one arrives),
# so it is generous enough that a loaded machine's DDS latency never drops one.
/**/learner:
  ros__parameters:
    critique_window: 1.0
    step_period: 0.02
    policy_timeout: 5.0
