"""The session's monitor node: it follows ``irldc/experience``, ``irldc/reward`` and ``irldc/mode``.

``irldc-session`` reads from it what its progress bars, its score curve and its end need: the
records, demonstrations and critiques the learner has published, the teacher's and the learner's
modes, the normalised score of each θ the estimator publishes, and (arena only, at the end) one
overhead camera frame with the pose the tracker found in it, for ``camera.png``. It also holds the
client of ``irldc/update_reward``, the estimator's final update, and, when a person's teacher has
exited, says ``pause`` on ``irldc/mode`` in its place (:meth:`Monitor.pause_robot`).
"""

from __future__ import annotations

import numpy as np
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_srvs.srv import Trigger

from irldc_ros_base import topics
from irldc_ros_base.conversions import quaternion_yaw

from . import messages as m


class Monitor(Node):
    """Follows the session: critiques used, θ after each update, the teacher's mode; grabs a camera frame.

    ``scorer`` scores each θ for the curve (critiques, normalised score); ``sim_time``: on the graph's clock;
    ``remaps``: ``-r`` rules, as the session's node processes get them (a real robot's webcam topics).
    """

    def __init__(self, world, scorer, sim_time=False, remaps=()):
        super().__init__("session_monitor", cli_args=["--ros-args", *remaps] if remaps else None,
                         parameter_overrides=[Parameter("use_sim_time", value=sim_time)])
        self.world, self.scorer = world, scorer
        self.critiques = 0
        self.demonstrations = 0
        self.records = 0
        self.last_step = -1            # the last step seen on irldc/experience (a record or a mode change)
        self.estimator_next = 0        # the first step the estimator lacks (its irldc/estimator_status)
        self.mode = None
        self.learner_mode = None
        self.estimator_mode = None     # the learner's mode as the estimator has read it (its irldc/estimator_status)
        self.estimator_missed = 0      # records the estimator never received (its irldc/estimator_status)
        self.curve = []            # (critiques, normalised score)
        self.decisions = 0         # irldc/decision messages
        self.requested = 0         # of them, the ones that asked for a critique (budget mode: irldc/critique_request)
        self._requests = {}
        self.frames, self.poses = {}, {}
        self.K = None
        self.capture = None        # (rgb (h, w, 3), (x, y, yaw)) of one frame and its tracked pose
        self.update_client = self.create_client(Trigger, topics.UPDATE_REWARD)
        topics.subscription(self, topics.EXPERIENCE, self.on_experience)
        topics.subscription(self, topics.REWARD, self.on_reward)
        topics.subscription(self, topics.MODE, self.on_mode)
        topics.subscription(self, topics.DECISION, self.on_decision)
        topics.subscription(self, topics.CRITIQUE_REQUEST, self.on_request)
        topics.subscription(self, topics.ESTIMATOR_STATUS, self.on_status)

    def pause_robot(self):
        """Mode ``pause`` on ``irldc/mode``, standing in for a teacher that has gone (it paused the robot as it
        exited; this makes sure no robot acts on untaught)."""
        self.mode_publisher = topics.publisher(self, topics.MODE)      # kept: its latched pause outlives this call
        self.mode_publisher.publish(m.pack_mode(m.PAUSE))

    def on_experience(self, msg):
        try:
            e = m.unpack_experience(msg, self.world.n_states, self.world.n_actions, mode_changes=True)
        except m.MessageError:
            return
        self.last_step = max(self.last_step, e.step)
        if isinstance(e, m.ModeChange):
            self.learner_mode = e.mode        # in order: every record of the learner is before it
            return
        self.records += 1
        self.demonstrations += int(e.source == m.DEMONSTRATION)
        self.critiques += int(e.source == m.OWN and e.critique != m.NO_CRITIQUE)

    def on_status(self, msg):
        try:
            status = m.unpack_estimator_status(msg, len(self.world.feature_names))
        except m.MessageError:
            return
        if status["mode"]:
            self.estimator_mode = status["mode"]
        self.estimator_missed = status["records_missed"]
        self.estimator_next = status["next_step"]

    def on_decision(self, msg):
        try:
            m.unpack_decision(msg, self.world.n_states, self.world.n_actions)
        except m.MessageError:
            return
        self.decisions += 1

    def on_request(self, msg):
        # Before each decision in budget mode; without it every decision asks (counted at the end).
        try:
            r = m.remember_request(self._requests, msg)
        except m.MessageError:
            return
        self.requested += int(bool(r.requested))

    def on_reward(self, msg):
        try:
            theta = m.unpack_reward(msg, self.world.feature_names)
        except m.MessageError:
            return
        if self.mode in (m.LEARN, m.SATISFIED):
            self.curve.append((self.critiques, float(self.scorer.normalised(theta))))

    def on_mode(self, msg):
        try:
            self.mode = m.unpack_mode(msg)
        except m.MessageError:
            return

    # ---- one camera frame with the pose the tracker found in it (arena only, at the end)
    def start_capture(self):
        topics.subscription(self, topics.IMAGE, self.on_image)
        topics.subscription(self, topics.CAMERA_INFO, self.on_camera_info)
        topics.subscription(self, topics.POSE, self.on_pose)

    def on_camera_info(self, msg):
        self.K = np.array(msg.k, dtype=float).reshape(3, 3)

    def on_image(self, msg):
        if msg.encoding != "rgb8" or len(msg.data) != msg.step * msg.height:
            return
        rows = np.frombuffer(bytes(msg.data), dtype=np.uint8).reshape(msg.height, msg.step)
        self.frames[(msg.header.stamp.sec, msg.header.stamp.nanosec)] = rows[:, :3 * msg.width].reshape(
            msg.height, msg.width, 3)
        self._match()

    def on_pose(self, msg):
        p = msg.pose
        self.poses[(msg.header.stamp.sec, msg.header.stamp.nanosec)] = (
            p.position.x, p.position.y, quaternion_yaw(p.orientation))
        self._match()

    def _match(self):
        # The tracker stamps a pose with its image's stamp: a shared stamp is a frame and its pose.
        both = sorted(set(self.frames) & set(self.poses))
        if both and self.K is not None and self.capture is None:
            self.capture = (self.frames[both[-1]], self.poses[both[-1]])
        for store in (self.frames, self.poses):
            for key in sorted(store)[:-30]:
                del store[key]
