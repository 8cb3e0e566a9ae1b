"""QoS in rosbag2 files and on the graph: what the recorder requests, stores, and the player offers.

rosbag2 stores, per topic, the QoS profiles its publishers offered (``offered_qos_profiles``, one per
publisher). The rules here are rosbag2_storage's ``qos.cpp`` of Jazzy:

- :func:`adapt_request_to_offers` (the recorder): reliable only if every publisher offers reliable,
  transient local only if every one offers it; so a subscription matches every publisher there is.
- :func:`adapt_offer_to_recorded_offers` (the player): the recorded profile if all recorded offers agree
  on what decides compatibility (reliability, durability, deadline, liveliness and its lease), else
  rosbag2's default offer (reliable, volatile).
- :func:`parse_offers`: every format rosbag2 wrote: metadata version ≤ 8 keeps the list as a YAML
  *string* with rmw's enum numbers (or ``''``), version 9 as a YAML list with names; the "infinite"
  durations of Foxy's RMW implementations are infinite.

Two choices beyond Jazzy, for this project's lose-nothing topics: the recorder's subscription keeps all
for a keep-all topic of the contract (``irldc/experience``), else keeps the last :data:`READER_DEPTH`
(Jazzy: 10); the player keeps
the recorded history when the offers know it (Jazzy resets it to keep last 10; DDS reports a remote
publisher's history as unknown) and otherwise the one given (the contract's: ``irldc/experience`` keep all).
"""

from __future__ import annotations

from typing import List, Sequence

from rclpy.duration import Duration, Infinite
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile, ReliabilityPolicy)
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

READER_DEPTH = 100          # the recorder's keep-last depth: deeper than any publisher's here, a busy recorder drops nothing
DEFAULT_DEPTH = 10          # rmw_qos_profile_default.depth: Rosbag2QoS{}
INFINITE = QosTime(9223372036, 854775807)                       # RMW_DURATION_INFINITE
FOXY_INFINITE = (QosTime(9223372036, 854775807), QosTime(0x7FFFFFFF, 0xFFFFFFFF), QosTime(0x7FFFFFFF, 0x7FFFFFFF))
ZERO = QosTime(0, 0)

_ENUMS = {"history": QosHistory, "reliability": QosReliability, "durability": QosDurability,
          "liveliness": QosLiveliness}
_TIMES = ("deadline", "lifespan", "liveliness_lease_duration")


class QosError(ValueError):
    """An ``offered_qos_profiles`` that is not one rosbag2 wrote; ``str()`` says what."""


def _enum(kind, value):
    enum = _ENUMS[kind]
    try:
        if type(value) is int:
            return enum(value)
        if isinstance(value, str):
            return enum[value.upper()]
    except (KeyError, ValueError):
        pass
    raise QosError(f"{kind}: {value!r} is not a QoS {kind} policy")


def _time(kind, value):
    if not (isinstance(value, dict) and all(type(value.get(k)) is int and value[k] >= 0 for k in ("sec", "nsec"))):
        raise QosError(f"{kind}: expected {{sec: n, nsec: n}}, got {value!r}")
    t = QosTime(value["sec"], value["nsec"])
    return INFINITE if t in FOXY_INFINITE else t


def parse_offers(value) -> List[Qos]:
    """``offered_qos_profiles`` as stored (a YAML string before version 9, a list since; ``''``: none)."""
    if isinstance(value, str):
        if not value.strip():
            return []
        import yaml
        try:
            value = yaml.load(value, Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader))
        except (yaml.YAMLError, RecursionError):
            raise QosError("not valid YAML") from None
    if value is None:
        return []
    if not isinstance(value, list) or not all(isinstance(p, dict) for p in value):
        raise QosError("expected a list of QoS profiles")
    offers = []
    for p in value:
        try:
            history = _enum("history", p["history"])
            depth = p.get("depth", 0)
            if type(depth) is not int or depth < 0:
                raise QosError(f"depth: expected an integer ≥ 0, got {depth!r}")
            offers.append(Qos(history, depth, _enum("reliability", p["reliability"]),
                              _enum("durability", p["durability"]), _time("deadline", p["deadline"]),
                              _time("lifespan", p["lifespan"]), _enum("liveliness", p["liveliness"]),
                              _time("liveliness_lease_duration", p["liveliness_lease_duration"]),
                              bool(p.get("avoid_ros_namespace_conventions", False))))
        except KeyError as exc:
            raise QosError(f"a profile has no {exc.args[0]}") from None
    return offers


def dump_offers(offers: Sequence[Qos]) -> list:
    """Version-9 ``offered_qos_profiles``: a list of mappings with the policies' names (rosbag2 qos.cpp)."""
    def time(t):
        return {"sec": t.sec, "nsec": t.nsec}
    return [{"history": q.history.name.lower(), "depth": q.depth, "reliability": q.reliability.name.lower(),
             "durability": q.durability.name.lower(), "deadline": time(q.deadline), "lifespan": time(q.lifespan),
             "liveliness": q.liveliness.name.lower(), "liveliness_lease_duration": time(q.liveliness_lease_duration),
             "avoid_ros_namespace_conventions": q.avoid_ros_namespace_conventions} for q in offers]


def _duration_time(d) -> QosTime:
    ns = d.nanoseconds
    return INFINITE if ns >= Infinite.nanoseconds else QosTime(ns // 10**9, ns % 10**9)


def bag_qos(profile) -> Qos:
    """An rclpy QoS profile (or a keep-last depth), e.g. a publisher's offer, as rosbag2 stores it."""
    if isinstance(profile, int):
        profile = QoSProfile(depth=profile)
    return Qos(QosHistory(int(profile.history)), profile.depth, QosReliability(int(profile.reliability)),
               QosDurability(int(profile.durability)), _duration_time(profile.deadline),
               _duration_time(profile.lifespan), QosLiveliness(int(profile.liveliness)),
               _duration_time(profile.liveliness_lease_duration), bool(profile.avoid_ros_namespace_conventions))


def _duration(t: QosTime):
    return Infinite if t == INFINITE else Duration(seconds=t.sec, nanoseconds=t.nsec)


def rclpy_qos(qos: Qos, history=None) -> QoSProfile:
    """A stored profile as an rclpy profile to publish with; ``history``: an rclpy profile whose history and depth
    to take when the stored one does not know them (DDS does not tell a publisher's history)."""
    known = qos.history in (QosHistory.KEEP_LAST, QosHistory.KEEP_ALL)
    if known:
        keep, depth = HistoryPolicy(qos.history.value), max(1, qos.depth)
    elif history is not None:
        keep, depth = history.history, history.depth
    else:
        keep, depth = HistoryPolicy.KEEP_LAST, DEFAULT_DEPTH
    return QoSProfile(history=keep, depth=max(1, depth), reliability=ReliabilityPolicy(qos.reliability.value),
                      durability=DurabilityPolicy(qos.durability.value), deadline=_duration(qos.deadline),
                      lifespan=_duration(qos.lifespan), liveliness=LivelinessPolicy(qos.liveliness.value),
                      liveliness_lease_duration=_duration(qos.liveliness_lease_duration),
                      avoid_ros_namespace_conventions=qos.avoid_ros_namespace_conventions)


def adapt_request_to_offers(offers: Sequence, history=None) -> QoSProfile:
    """The subscription QoS that matches every publisher offering ``offers`` (rclpy profiles), rosbag2's rule.
    History (it does not decide matching; DDS reports a publisher's as unknown): ``history``'s (an rclpy profile,
    the contract's) if given, else keep all if a publisher says keep all; keep last at least :data:`READER_DEPTH`."""
    reliable = all(o.reliability == ReliabilityPolicy.RELIABLE for o in offers)      # none: Rosbag2QoS{}, reliable
    latched = bool(offers) and all(o.durability == DurabilityPolicy.TRANSIENT_LOCAL for o in offers)
    keep_all = (history.history == HistoryPolicy.KEEP_ALL if history is not None
                else any(o.history == HistoryPolicy.KEEP_ALL for o in offers))
    depths = [o.depth for o in offers] + ([history.depth] if history is not None else [])
    return QoSProfile(history=HistoryPolicy.KEEP_ALL if keep_all else HistoryPolicy.KEEP_LAST,
                      depth=max([READER_DEPTH] + depths),
                      reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


def mixed_offers(topic, offers: Sequence) -> List[str]:
    """rosbag2's warnings for offers that are neither all reliable nor all best effort (or durable)."""
    warnings = []
    reliable = sum(o.reliability == ReliabilityPolicy.RELIABLE for o in offers)
    latched = sum(o.durability == DurabilityPolicy.TRANSIENT_LOCAL for o in offers)
    if 0 < reliable < len(offers):
        warnings.append(f"some, but not all, publishers on {topic} offer reliable: recording best effort, which "
                        "connects to all of them (messages of a reliable one may be dropped)")
    if 0 < latched < len(offers):
        warnings.append(f"some, but not all, publishers on {topic} offer transient local: recording volatile, which "
                        "connects to all of them (their earlier latched messages are not retrieved)")
    return warnings


def _effectively_same(a: Qos, b: Qos):
    return (a.reliability, a.durability, a.deadline, a.liveliness, a.liveliness_lease_duration) == (
        b.reliability, b.durability, b.deadline, b.liveliness, b.liveliness_lease_duration)


def adapt_offer_to_recorded_offers(offers: Sequence[Qos], history=None):
    """``(rclpy profile to publish with, warning or None)`` for a topic recorded with ``offers`` (Jazzy's rule)."""
    default = QoSProfile(depth=DEFAULT_DEPTH) if history is None else QoSProfile(
        history=history.history, depth=max(1, history.depth))
    if not offers:
        return default, None
    if all(_effectively_same(offers[0], o) for o in offers[1:]):
        known = [o for o in offers if o.history in (QosHistory.KEEP_LAST, QosHistory.KEEP_ALL)]
        keep_all = [o for o in known if o.history == QosHistory.KEEP_ALL]
        pick = (keep_all or sorted(known, key=lambda o: -o.depth) or offers)[0]
        return rclpy_qos(pick, history), None
    return default, "its publishers offered different QoS profiles: playing with the default offer (reliable, volatile)"
