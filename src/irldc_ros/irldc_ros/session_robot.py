"""The robot of an arena ``irldc-session``: the pybullet stand-in (``--robot sim``) or a real e-puck (``--robot real``).

``--robot sim`` (the default) starts ``sim`` (``epuck_sim``, pybullet) and irldc_ros's ``tracker``, every
node on the sim's clock (``use_sim_time``). ``--robot real`` starts no simulator and imports no pybullet:
the ``tracker`` on a real webcam's topics (``--camera-topic``, its ``/compressed`` found on the graph,
``--camera-info-topic``) and the learner's arena body on the e-puck driver's ``cmd_vel`` and ``odom``
(``--cmd-vel-topic``, ``--odom-topic``: remapped for every node of the session), all on the wall
clock. A real robot cannot be put back by a service: each episode starts where the robot stands (the
learner's ``respawn_service`` empty). The drivers it was written against are named in docs/GUIDE.md
("A real e-puck and webcam"): the e-puck2's ROS 2 driver (``epuck_ros2``: ``cmd_vel`` in, ``odom``
out) and ``usb_cam`` / ``v4l2_camera`` (``image_raw``, ``image_raw/compressed``, ``camera_info``).
"""

from __future__ import annotations

from .session_plan import ROBOT_NODES

SIM_PACKAGE = "epuck_sim"
ROBOT_PACKAGES = {"sim": SIM_PACKAGE, "tracker": "irldc_ros", "collect_transitions": SIM_PACKAGE}
ROBOTS = ("sim", "real")


def add_robot_arguments(p):
    """The session's ``--robot`` flags (on ``argparse`` parser ``p``)."""
    p.add_argument("--robot", choices=ROBOTS, default="sim",
                   help="arena: the pybullet e-puck and camera (sim, default) or a real e-puck and webcam (real: "
                        "the tracker on --camera-topic, the learner on --cmd-vel-topic and --odom-topic, no "
                        "simulator)")
    p.add_argument("--sim-webcam", default=None, metavar="CONDITION",
                   help="--robot sim: render the camera as a webcam would see it, one condition of the degradation "
                        "suite (epuck_sim.webcam.SUITE: e.g. 'webcam', tilted 12°, k1 -0.2, noise, blur, JPEG 60)")
    p.add_argument("--camera-topic", default="overhead_camera/image_raw",
                   help="--robot real: the webcam's raw image topic; its /compressed is used if that is what "
                        "speaks (default: %(default)s)")
    p.add_argument("--camera-info-topic", default="overhead_camera/camera_info",
                   help="--robot real: the webcam's camera_info topic (K and the plumb-bob D) (default: %(default)s)")
    p.add_argument("--camera-transport", choices=("auto", "raw", "compressed"), default="auto",
                   help="--robot real: which of the image topics the tracker reads (default: %(default)s)")
    p.add_argument("--cmd-vel-topic", default="cmd_vel",
                   help="--robot real: the e-puck driver's velocity command topic (default: %(default)s)")
    p.add_argument("--odom-topic", default="odom",
                   help="--robot real: the e-puck driver's odometry topic (default: %(default)s)")


def robot_problem(args, plan):
    """The ``--robot`` flags' problem as one line, or None."""
    real = args.robot == "real"
    if real and not plan.arena:
        return f"--robot real: drives an e-puck in an arena domain; --domain {args.domain} is not one"
    if real and args.collect:
        return ("--robot real with --collect: collect_transitions is the simulator's; collect on the real robot "
                "with it started by hand (docs/GUIDE.md) and pass --transition-model")
    if not real and any(getattr(args, name) != default for name, default in (
            ("camera_topic", "overhead_camera/image_raw"), ("camera_info_topic", "overhead_camera/camera_info"),
            ("camera_transport", "auto"), ("cmd_vel_topic", "cmd_vel"), ("odom_topic", "odom"))):
        return "--camera-*, --cmd-vel-topic and --odom-topic are for --robot real (the sim has its own topics)"
    if args.sim_webcam is not None and real:
        return "--sim-webcam: a condition of the simulated camera; --robot real has its own camera"
    return None


def sim_time(args, plan):
    """Whether the session's nodes run on the simulator's clock."""
    return plan.arena and args.robot == "sim"


def robot_nodes(args):
    """The robot's nodes the session starts (each from :data:`ROBOT_PACKAGES`)."""
    return ROBOT_NODES if args.robot == "sim" else tuple(n for n in ROBOT_NODES if ROBOT_PACKAGES[n] != SIM_PACKAGE)


def robot_parameters(args, plan, params):
    """``params`` (:func:`~irldc_ros.session_plan.node_parameters`) for the robot in use: on a real one, no
    simulator, the wall clock, episodes from where the robot stands and the tracker on the webcam's topics."""
    if not plan.arena:
        return params
    if args.robot == "sim":
        if args.sim_webcam is not None:           # the sim knows its suite (and refuses a name it does not)
            params["sim"]["webcam"] = args.sim_webcam
        return params
    params.pop("sim", None)
    for node in params.values():
        node.pop("use_sim_time", None)
    params["learner"]["respawn_service"] = ""
    params["tracker"].update({"image_topic": args.camera_topic, "camera_info_topic": args.camera_info_topic,
                              "transport": args.camera_transport})
    return params


def robot_remaps(args):
    """``-r`` rules for every node process of a session on a real robot: the driver's ``cmd_vel`` and ``odom``,
    and the webcam's topics (for the teaching page's camera view; the tracker is told them by parameter)."""
    if args.robot != "real":
        return []
    rules = [("cmd_vel", args.cmd_vel_topic), ("odom", args.odom_topic),
             ("overhead_camera/image_raw", args.camera_topic),
             ("overhead_camera/image_raw/compressed", args.camera_topic + "/compressed"),
             ("overhead_camera/camera_info", args.camera_info_topic)]
    return [a for name, topic in rules if topic != name for a in ("-r", f"{name}:={topic}")]
