"""The session's rosbag2: the ``recorder`` started first on ``--out``'s ``bag``, read before any teacher acts,
closed last; a refused session's empty bag removed (docs/GUIDE.md, "irldc-session")."""

from __future__ import annotations

import shutil
import time

import yaml
from rclpy.parameter import Parameter

from irldc_core.failures import CONFIG_ERROR_STATUS
from irldc_ros_base import topics

from .packages import executable
from .session_robot import sim_time
from .supervisor import SessionFailed, node_argv

# The session's bag: every contract topic but the ones derived from θ (policy, reward map) and the sim's odometry
# (megabytes; the tracked epuck/pose is recorded).
BAG_EXCLUDE = ("irldc/policy", "irldc/reward_map", "odom")
RECORDER_READY_S = 60.0      # wall seconds for the recorder to come onto the graph


def bag_path(out):
    """Where this session's bag goes: ``out/bag``, or ``out/bag-2``, … beside an interrupted session's (kept)."""
    path, n = out / "bag", 1
    while path.exists() or path.is_symlink():
        n += 1
        path = out / f"bag-{n}"
    return path


def start_recorder(args, plan, children, out, nodes):
    """Start the ``recorder`` on the session's bag (a new folder in ``out``): a process beside the node processes,
    else a node appended to ``nodes``; the bag's path, None with ``--no-bag``."""
    if args.no_bag:
        return None
    bag = bag_path(out)
    params = {"output": str(bag.resolve()), "exclude": list(BAG_EXCLUDE)}
    if sim_time(args, plan):
        params["use_sim_time"] = True
    if plan.processes:
        children.start("recorder", node_argv(executable("recorder"), [], params, out / "params" / "recorder.yaml"),
                       out / "recorder.log")
    else:
        from .recorder import Recorder
        nodes.append(Recorder(parameter_overrides=[Parameter(k, value=v) for k, v in params.items()]))
    return bag


def wait_for_recorder(children, monitor):
    """Return once the recorder reads the experience stream (before any teacher acts, so that it hears every
    record); :class:`SessionFailed` or the recorder's refusal if it exits first."""
    if "recorder" not in children.procs:
        return                    # a node of this process: its reader is matched as the others are made
    proc = children.procs["recorder"][0]
    topic = monitor.resolve_topic_name(topics.EXPERIENCE.name)
    deadline = time.monotonic() + RECORDER_READY_S
    while not any(i.node_name == "recorder" for i in monitor.get_subscriptions_info_by_topic(topic)):
        if proc.poll() is not None:
            if proc.returncode == CONFIG_ERROR_STATUS:
                raise children.refused("recorder")
            raise SessionFailed(f"the recorder exited with status {proc.returncode}; {children.where('recorder')}\n"
                                f"{children.tail('recorder')}")
        if time.monotonic() > deadline:
            raise SessionFailed(f"the recorder is not on the graph after {RECORDER_READY_S:.0f} s; "
                                f"{children.where('recorder')}")
        time.sleep(0.05)          # the graph is kept up to date by DDS itself: no spinning needed


def stop_recorder(children, bag, nodes):
    """Close the session's bag (the recorder takes what DDS still holds, then closes it); the number of messages
    on ``irldc/experience`` it holds (records and mode changes). :class:`SessionFailed` if the recorder failed."""
    if "recorder" not in children.procs:
        next(node for node in nodes if node.get_name() == "recorder").finish()
        return bag_experience_count(bag)
    children.stop(names=["recorder"], grace=20.0)
    code = children.procs["recorder"][0].returncode
    if code != 0:
        raise SessionFailed(f"the recorder exited with status {code}; {children.where('recorder')}\n"
                            f"{children.tail('recorder')}")
    return bag_experience_count(bag)


def bag_experience_count(bag):
    """Messages on ``irldc/experience`` that the closed bag's ``metadata.yaml`` lists (0 if it cannot be read)."""
    try:
        info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        return sum(int(t["message_count"]) for t in info["topics_with_message_count"]
                   if t["topic_metadata"]["name"] == "/" + topics.EXPERIENCE.name)
    except (OSError, yaml.YAMLError, KeyError, TypeError, ValueError):
        return 0


def remove_empty_bag(bag):
    """Remove the bag of a refused session (the recorder has stopped) if it holds no experience record."""
    if bag.is_dir() and (bag / "metadata.yaml").is_file() and bag_experience_count(bag) == 0:
        shutil.rmtree(bag, ignore_errors=True)
