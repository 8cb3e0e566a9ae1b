"""Which publisher an ordered stream is read from: the one first accepted, until it leaves (issue 29).

DDS has no authentication: any process on the domain may publish on ``irldc/experience``. A record forged at
the learner's next step would be taken and the learner's own refused as "not after the last". rclpy (Jazzy)
gives a message's publication sequence number (``MessageInfo``), not its publisher's GID; a DDS writer
numbers its samples 1, 2, 3, … with no gap, and the learner's records and mode changes are one writer's. So:

- the stream is tied to the publisher of the first message taken; a message whose sequence number is the
  last taken one's plus one comes from it and is taken;
- any other comes from another publisher, and is refused while the tied one is on the graph — unless the tied
  one has left the graph (its GID gone: a learner stopped) or a new publisher with its node name has come (a
  learner started again; one killed stays on the graph until its DDS lease ends, 20 s); then the stream is
  tied to the new publisher.

This keeps a learner's records from being displaced by another process's; it is not authentication (a
process that names its node as the learner's, or that publishes exactly in the learner's numbering, gets
through: DDS security, SROS2, is the answer to that). A plain object: the node gives it each message's
sequence number and, when asked, the topic's publishers.
"""

from __future__ import annotations

from typing import Callable, Iterable, Optional, Tuple

from irldc_ros_base import topics

from .messages import MessageError

UNKNOWN_NODE = "_NODE_NAME_UNKNOWN_"    # the graph's name for an endpoint whose node it has not learned yet

Publisher = Tuple[tuple, str]           # (GID, fully qualified node name)


class PublisherTie:
    """``take(sequence, publishers)``: whether the message comes from the stream's publisher (see the module).

    ``publishers()`` returns the topic's publishers now, ``[(gid, node name)]``; it is called only for a
    message that does not continue the tied numbering, and until the tied publisher is identified.
    """

    def __init__(self):
        self.last = None                # sequence number of the last message taken
        self.known = frozenset()        # GIDs on the topic when the stream was tied
        self.gid = None                 # the tied publisher's GID and node name, once the graph shows them
        self.name = None
        self.retied = 0                 # times the stream moved to a new publisher (a learner started again)

    def take(self, sequence: Optional[int], publishers: Callable[[], Iterable[Publisher]]) -> bool:
        if sequence is None:            # a middleware that does not number its samples: nothing to go by
            return True
        if self.last is None or sequence == self.last + 1:
            if self.last is None:
                self._tie(list(publishers()))
            elif self.gid is None or self.name is None:
                self._identify(list(publishers()))
            self.last = sequence
            return True
        now = list(publishers())
        if not self._replaced(now):
            return False
        self._tie(now)
        self.last = sequence
        self.retied += 1
        return True

    def _tie(self, now):
        self.known = frozenset(gid for gid, _ in now)
        self.gid = None                 # (the node name stays: a learner started again has the same one)
        self._identify(now)

    def _identify(self, now):
        """The tied publisher is the topic's only one (with two or more, it is found later, when it is)."""
        if len(now) == 1:
            gid, name = now[0]
            self.gid = gid
            if not name.endswith(UNKNOWN_NODE):
                self.name = name

    def _replaced(self, now) -> bool:
        gids = {gid for gid, _ in now}
        if self.gid is not None and self.gid not in gids:
            return True                                     # it left the graph
        return self.name is not None and any(gid not in self.known and name == self.name for gid, name in now)


def tied_subscription(node, topic, diag, callback, stream_name="this session's records"):
    """Subscribe ``node`` to ``topic`` (an irldc_ros_base.topics entry) read from one publisher only: a message
    from another is rejected (a warning, ``other_publisher`` in ``diag``) and never reaches ``callback(msg)``."""
    tie = PublisherTie()
    name = topic.name

    def publishers():
        infos = node.get_publishers_info_by_topic(node.resolve_topic_name(name))
        return [(tuple(i.endpoint_gid), f"{i.node_namespace.rstrip('/')}/{i.node_name}") for i in infos]

    def on_message(msg, info):
        retied = tie.retied
        if not tie.take(info.get("publication_sequence_number"), publishers):
            diag.reject(name, MessageError(
                "other_publisher", f"{name}: a message from a publisher other than the one {stream_name} come "
                f"from ({tie.name or 'the first one'}, still on the graph); the learner's own record at that step "
                "is kept"))
            return
        if tie.retied != retied:
            node.get_logger().warning(f"{name}: records now come from a new publisher ({tie.name or 'unnamed'}): "
                                      "the learner started again")
        callback(msg)

    topics.subscription(node, topic, on_message)
    return tie
