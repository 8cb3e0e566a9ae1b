"""The paper's experiments as named, reproducible runs (``irldc-experiment``; docs/RESULTS.md).

``STUDIES`` maps a sub-command name to a :class:`~.registry.Study`; the paper's
simulated-navigation studies (§5.1) register themselves from :mod:`.paper`.
Another domain adds its studies with :func:`~.registry.register`.
"""

from .registry import STUDIES, Study, register
from . import paper  # noqa: F401  (registers the paper's studies)
from . import highway  # noqa: F401  (registers the highway study, paper §5.2)
from . import epuck  # noqa: F401  (registers the e-puck arena studies, paper §5.3)

__all__ = ["STUDIES", "Study", "register"]
