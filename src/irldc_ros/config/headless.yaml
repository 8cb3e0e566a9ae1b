# Overrides for headless sessions with the simulated teacher (irldc-session):
# no person is watching, so the learner need not wait long for critiques.
/**/learner:
  ros__parameters:
    critique_window: 0.3
    step_period: 0.02
    policy_timeout: 5.0
