"""The ROS 2 ground every node of the workspace stands on, written once.

Both the learner's nodes (``irldc_ros``) and the e-puck stand-in for hardware
(``epuck_sim``) build on this package, so neither needs the other for its
plumbing; it depends only on ``irldc_core`` (pure, no ROS) and ROS itself.

- :mod:`.topics`: the topic table of ARCHITECTURE.md ("Topics"): relative names,
  message types, QoS; the services and frames.
- :mod:`.params`: parameters declared with descriptors (description, range,
  choices, read-only); :class:`~.params.ParameterError`.
- :mod:`.diagnostics`: one ``DiagnosticStatus`` per node on ``diagnostics``, and
  the one scheme of rejection counts (:func:`~.diagnostics.rejection_keys`).
- :mod:`.node_main`: a node's ``main``: init, build, spin, stop cleanly, destroy.
- :mod:`.conversions`: stamps from integer nanoseconds, planar orientations.
"""
