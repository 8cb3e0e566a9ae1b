"""The teaching protocol, as plain logic on an injected clock (no ROS, no threads).

- :mod:`.rules`: which decision an answer is for, and whether it is taken (the critique windows,
  the refusals and their words);
- :mod:`.acting`: the learner's acting loop (events in, records out);
- :mod:`.settings`: the learner's run-time parameters and the acting side of the batch schedule;
- :mod:`.stream`: the experience stream as the learner sends it (in order, held, kept, sent again);
- :mod:`.intake`, :mod:`.sessions`, :mod:`.session_record`: the estimator's side (records taken, its
  session and log, a log refitted: ``replay_log``);
- :mod:`.bodies`: the simulated bodies (grid, highway); :mod:`.local`: learner loop and estimator session
  wired in one process on a simulated clock (``irldc-teach``, ``irldc-highway``).

The learner node, ``teleop_key``, ``teach_web`` and the simulated person call these and only carry
their results over topics.
"""

from .rules import (ALLOWED, GRACE, LATEST, MODE_HINTS, REACTION, REFUSALS, CritiqueWindows, Verdict,  # noqa: F401
                    meant_step, mode_refusal, refusal_words)
