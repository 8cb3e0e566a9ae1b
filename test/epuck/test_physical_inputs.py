"""Issue 29, the physical inputs: every velocity, pose, intrinsics and image is range-checked where it enters.

Plain unit tests of :mod:`irldc_ros.epuck.inputs` (the hostile cases the testers found,
and a fuzz: nothing but :class:`~irldc_ros.epuck.inputs.InputError` comes out), of the
rate-limited refusals, and of :class:`~irldc_ros.epuck.arena_body.ArenaBody` on an
injected clock: a body that loses its pose ends the action after ``pose_timeout``.
"""

import math

import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped, Twist
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from nav_msgs.msg import Odometry
from sensor_msgs.msg import CameraInfo, Image

from irldc_core import ArenaWorld
from irldc_core.domains.arena import FORWARD, STAY
from irldc_ros_base.conversions import stamp, yaw_quaternion
from irldc_ros.epuck import inputs
from irldc_ros.epuck.arena_body import POSE_TIMEOUT, ArenaBody
from irldc_ros.epuck.inputs import InputError
from irldc_ros_base.diagnostics import Refusals
from irldc_ros.epuck.robot import TOP_SPEED, TOP_TURN
from epuck_sim.simulation import CameraModel, wheel_speeds

WORLD = ArenaWorld("arena_a")
BOUNDS = inputs.ArenaBounds.of(WORLD)
# 1500 cases for each of the four checks: ~15 s each on a loaded 2-core machine
FUZZ = settings(max_examples=1500, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow])


def twist(v=0.0, w=0.0, **others):
    msg = Twist()
    msg.linear.x, msg.angular.z = v, w
    for name, value in others.items():              # linear_y=..., angular_x=...
        part, axis = name.split("_")
        setattr(getattr(msg, part), axis, value)
    return msg


def pose_msg(x, y, yaw=0.0, *, t=1.0, frame="arena", q=None):
    msg = PoseStamped()
    msg.header.frame_id = frame
    msg.header.stamp = stamp(int(round(t * 1e9)))
    msg.pose.position.x, msg.pose.position.y = x, y
    msg.pose.orientation = yaw_quaternion(yaw) if q is None else q
    return msg


def odom_msg(x, y, yaw=0.0, *, t=1.0, v=0.0):
    msg = Odometry()
    msg.header.frame_id = "odom"
    msg.header.stamp = stamp(int(round(t * 1e9)))
    msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
    msg.pose.pose.orientation = yaw_quaternion(yaw)
    msg.twist.twist.linear.x = v
    return msg


def camera_info(K=None, width=640, height=480):
    msg = CameraInfo(width=width, height=height)
    msg.k = (CameraModel().K if K is None else np.asarray(K, dtype=float)).ravel().tolist()
    return msg


def image(width=640, height=480, encoding="rgb8", step=None, size=None):
    step = 3 * width if step is None else step
    return Image(width=width, height=height, encoding=encoding, step=step,
                 data=bytes(step * height if size is None else size))


def reason(check, *args):
    with pytest.raises(InputError) as info:
        check(*args)
    return info.value.reason


# ---------------------------------------------------------------- cmd_vel
def test_a_cmd_vel_of_1e308_is_refused_as_too_fast():
    assert reason(inputs.check_twist, twist(1e308)) == "too_fast"
    assert reason(inputs.check_twist, twist(0.0, -1e308)) == "too_fast"


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_a_non_finite_cmd_vel_is_refused_in_any_component(bad):
    assert reason(inputs.check_twist, twist(bad)) == "not_finite"
    assert reason(inputs.check_twist, twist(0.0, bad)) == "not_finite"
    assert reason(inputs.check_twist, twist(linear_y=bad)) == "not_finite"
    assert reason(inputs.check_twist, twist(angular_x=bad)) == "not_finite"


def test_the_e_pucks_limits_are_accepted_and_give_finite_wheel_speeds():
    for v, w in [(TOP_SPEED, 0.0), (-TOP_SPEED, TOP_TURN), (0.0, -TOP_TURN), (0.05, 1.0)]:
        assert inputs.check_twist(twist(v, w)) == (v, w)
        left, right = wheel_speeds(v, w)
        assert max(abs(left), abs(right)) * 0.0205 <= TOP_SPEED + 1e-12
    assert reason(inputs.check_velocity, TOP_SPEED * 1.001, 0.0) == "too_fast"
    assert reason(inputs.check_velocity, 0.0, TOP_TURN * 1.001) == "too_fast"
    assert reason(inputs.check_velocity, "0.1", 0.0) == "not_a_number"
    assert reason(inputs.check_velocity, 10 ** 400, 0.0) == "not_finite"


def test_the_simulation_refuses_a_command_of_1e308_keeps_the_last_one_and_stays_finite(arena_sim):
    arena_sim.place(0.3, 0.3, 0.0)
    arena_sim.command(0.05, 0.0)
    for bad in (1e308, math.nan):
        with pytest.raises(InputError):
            arena_sim.command(bad, 0.0)
    arena_sim.step(0.2)
    assert all(math.isfinite(v) for v in (*arena_sim.odometry(), *arena_sim.ground_truth()))
    assert arena_sim.odometry().v == pytest.approx(0.05)


# ---------------------------------------------------------------- epuck/pose and odom
def test_a_pose_10_m_off_the_arena_is_refused():
    assert reason(inputs.check_arena_pose, pose_msg(10.3, 0.3), BOUNDS) == "off_arena"
    assert reason(inputs.check_arena_pose, pose_msg(0.3, -10.0), BOUNDS) == "off_arena"


def test_a_pose_within_the_margin_is_accepted_and_one_beyond_is_not():
    m = inputs.POSE_MARGIN
    assert inputs.check_arena_pose(pose_msg(-m, WORLD.height + m, 1.0, t=2.5), BOUNDS) == \
        pytest.approx((2.5, -m, WORLD.height + m, 1.0))
    assert reason(inputs.check_arena_pose, pose_msg(WORLD.width + m + 1e-6, 0.3), BOUNDS) == "off_arena"


def test_a_pose_must_be_finite_in_frame_arena_with_a_unit_quaternion():
    from geometry_msgs.msg import Quaternion
    assert reason(inputs.check_arena_pose, pose_msg(math.nan, 0.3), BOUNDS) == "not_finite"
    assert reason(inputs.check_arena_pose, pose_msg(0.3, 0.3, frame="map"), BOUNDS) == "wrong_frame"
    assert reason(inputs.check_arena_pose, pose_msg(0.3, 0.3, q=Quaternion(w=0.0)), BOUNDS) == "not_unit_quaternion"
    assert reason(inputs.check_arena_pose, pose_msg(0.3, 0.3, q=Quaternion(z=2.0, w=0.0)), BOUNDS) == \
        "not_unit_quaternion"
    assert reason(inputs.check_arena_pose, pose_msg(0.3, 0.3, q=Quaternion(z=math.inf)), BOUNDS) == "not_finite"
    bad_stamp = pose_msg(0.3, 0.3)
    bad_stamp.header.stamp.nanosec = 2_000_000_000
    assert reason(inputs.check_arena_pose, bad_stamp, BOUNDS) == "bad_stamp"


def test_odometry_is_refused_out_of_range_or_not_finite_and_accepted_off_the_arena():
    assert inputs.check_odometry(odom_msg(-12.0, 40.0, 0.5)) == pytest.approx((1.0, -12.0, 40.0, 0.5))
    assert reason(inputs.check_odometry, odom_msg(1e300, 0.0)) == "out_of_range"
    assert reason(inputs.check_odometry, odom_msg(0.0, math.nan)) == "not_finite"
    assert reason(inputs.check_odometry, odom_msg(0.0, 0.0, v=math.inf)) == "not_finite"


# ---------------------------------------------------------------- camera_info and images
@pytest.mark.parametrize("scale", [1e-300, 1e300, 1e-3, 1e3])
def test_camera_info_with_focal_lengths_scaled_far_is_refused(scale):
    K = CameraModel().K
    K[:2] *= scale                                  # fx, fy, cx, cy: K[2, 2] stays 1
    assert reason(inputs.check_camera_info, camera_info(K)) == "focal_out_of_range"


@pytest.mark.parametrize("scale", [1e-300, 1e300])
def test_camera_info_with_the_whole_matrix_scaled_is_not_a_camera_matrix(scale):
    assert reason(inputs.check_camera_info, camera_info(CameraModel().K * scale)) == "not_a_camera_matrix"


def test_the_sims_camera_info_is_accepted_over_its_whole_field_of_view_range():
    for fov in (10.0, 46.0, 120.0):                 # the sim's camera_fov parameter range
        for width, height in ((640, 480), (64, 48), (1920, 1080)):
            K = CameraModel(width=width, height=height, fov_deg=fov).K
            got = inputs.check_camera_info(camera_info(K, width, height))
            assert (got.width, got.height) == (width, height) and np.array_equal(got.K, K)


def test_camera_info_needs_a_plausible_size_square_pixels_and_the_principal_point_on_the_image():
    K = CameraModel().K
    assert reason(inputs.check_camera_info, camera_info(K, width=0)) == "bad_size"
    assert reason(inputs.check_camera_info, camera_info(K, height=100_000)) == "bad_size"
    assert reason(inputs.check_camera_info, camera_info(K * [[-1], [1], [1]])) == "focal_out_of_range"
    anisotropic = K.copy()
    anisotropic[0, 0] *= 3.0
    assert reason(inputs.check_camera_info, camera_info(anisotropic)) == "focal_out_of_range"
    off = K.copy()
    off[0, 2] = 700.0
    assert reason(inputs.check_camera_info, camera_info(off)) == "principal_point_off_image"
    nan = K.copy()
    nan[1, 1] = math.nan
    assert reason(inputs.check_camera_info, camera_info(nan)) == "not_finite"


def test_an_image_is_checked_for_encoding_size_and_the_camera_infos_size():
    intrinsics = inputs.check_camera_info(camera_info())
    assert inputs.check_image(image(), intrinsics).shape == (480, 640, 3)
    assert inputs.check_image(image(encoding="bgr8", step=640 * 3 + 64)).shape == (480, 640, 3)
    assert inputs.check_image(image(encoding="mono8", step=640)).shape == (480, 640, 3)
    assert reason(inputs.check_image, image(encoding="16UC1")) == "bad_encoding"
    assert reason(inputs.check_image, image(step=100)) == "bad_size"
    assert reason(inputs.check_image, image(size=10)) == "bad_size"
    assert reason(inputs.check_image, image(width=0, height=0)) == "bad_size"
    assert reason(inputs.check_image, image(width=5000, height=1)) == "bad_size"
    assert reason(inputs.check_image, image(width=320, height=240), intrinsics) == "size_mismatch"


# ---------------------------------------------------------------- refusals: counted, warned once a period
class Logger:
    def __init__(self):
        self.warnings, self.infos = [], []

    def warning(self, text, **_):
        self.warnings.append(text)

    def info(self, text, **_):
        self.infos.append(text)

    error = warning


def test_a_flood_of_refusals_is_all_counted_with_one_warning_per_period():
    log, counts, now = Logger(), {}, [0.0]
    refuse = Refusals(log, lambda k: counts.__setitem__(k, counts.get(k, 0) + 1), period=5.0, clock=lambda: now[0])
    error = InputError("too_fast", "cmd_vel: linear.x = 1e+308 m/s is beyond ...")
    for i in range(300):                            # 30 Hz for 10 s
        now[0] = i / 30
        refuse("cmd_vel", error)
    assert counts == {"rejected total": 300, "rejected cmd_vel": 300, "rejected cmd_vel too_fast": 300}
    assert len(log.warnings) == 2 and "149 more like it" in log.warnings[1]
    refuse("cmd_vel", InputError("not_finite", "cmd_vel: NaN"))      # another reason: said at once
    assert len(log.warnings) == 3 and "not_finite" in log.warnings[2]


# ---------------------------------------------------------------- the arena body on an injected clock
class Timer:
    def __init__(self, node, period, callback):
        self.node, self.period, self.callback = node, period, callback
        self.timer_period_ns = int(period * 1e9)
        self.reset()

    def reset(self):
        self.due = self.node.t + self.period


class Publisher:
    def __init__(self):
        self.sent = []

    def publish(self, msg):
        self.sent.append(msg)


class FakeNode:
    """What ArenaBody uses of a node, with a clock the test moves (``advance``) and no DDS."""

    def __init__(self):
        self.t, self.timers, self.subs, self.pubs, self.logger = 0.0, [], {}, {}, Logger()

    def get_clock(self):
        return self

    def now(self):
        return type("Time", (), {"nanoseconds": int(round(self.t * 1e9))})

    def get_logger(self):
        return self.logger

    def create_publisher(self, _type, name, _qos):
        return self.pubs.setdefault(name, Publisher())

    def create_subscription(self, _type, name, callback, _qos, **_):
        self.subs[name] = callback

    def create_timer(self, period, callback, **_):
        self.timers.append(Timer(self, period, callback))
        return self.timers[-1]

    def advance(self, dt):
        self.t += dt
        for timer in self.timers:
            if self.t >= timer.due - 1e-9:
                timer.due += timer.period
                timer.callback()


class Robot:
    """A kinematic e-puck that follows the body's cmd_vel; its camera fix can be moved off by ``offset``."""

    def __init__(self, node, x, y, yaw):
        self.node, self.pose, self.odom = node, [x, y, yaw], [0.0, 0.0, 0.0]
        self.offset = None

    def step(self, dt, camera=True):
        sent = self.node.pubs["cmd_vel"].sent
        v, w = (sent[-1].linear.x, sent[-1].angular.z) if sent else (0.0, 0.0)
        for p in (self.pose, self.odom):
            p[0] += v * math.cos(p[2]) * dt
            p[1] += v * math.sin(p[2]) * dt
            p[2] += w * dt
        self.node.advance(dt)
        self.node.subs["odom"](odom_msg(*self.odom, t=self.node.t))
        if camera:
            x, y, yaw = self.pose
            dx, dy = self.offset or (0.0, 0.0)
            self.node.subs["epuck/pose"](pose_msg(x + dx, y + dy, yaw, t=self.node.t))

    def run(self, seconds, camera=True, until=None):
        for _ in range(int(round(seconds / 0.025))):
            self.step(0.025, camera)
            if until is not None and until():
                return True
        return False


@pytest.fixture
def body_and_robot():
    node = FakeNode()
    body = ArenaBody(node, WORLD)
    body.refuse.clock = lambda: node.t              # warnings paced by the injected clock too
    robot = Robot(node, *WORLD.state_pose(WORLD.state(1, 1, 0)))
    robot.run(0.5)
    assert body.state() == WORLD.state(1, 1, 0)
    return node, body, robot


def polled(body, results):
    results.append(body.poll())
    return results[-1] is not None


def test_an_action_ends_as_usual_when_poses_keep_coming(body_and_robot):
    node, body, robot = body_and_robot
    assert body.poll() is None
    body.execute(FORWARD)
    results = []
    assert robot.run(10.0, until=lambda: polled(body, results))
    assert results[-1] == WORLD.state(1, 2, 0) and body.observed
    assert body.poll() is None                      # said once


def test_poses_10_m_off_for_12_s_mid_action_end_the_action_after_the_pose_timeout(body_and_robot):
    node, body, robot = body_and_robot
    body.execute(FORWARD)
    robot.run(0.5)                                  # under way, not there yet
    assert body.busy and body.poll() is None
    t_last = node.t
    robot.offset = (10.0, 0.0)
    results = []
    ended = robot.run(12.0, until=lambda: polled(body, results))
    assert ended, "the action never ended: the learner would stay busy"
    assert t_last + POSE_TIMEOUT < node.t <= t_last + POSE_TIMEOUT + 0.1
    where = WORLD.pose_to_state(*robot.pose)        # stopped where the last fix, carried by odometry, put it
    assert results[-1] == where and not body.observed and not body.busy
    assert body.counters["actions ended without a pose"] == 1
    ending = [w for w in node.logger.warnings if "ended without a pose" in w]
    assert len(ending) == 1 and WORLD.describe(where) in ending[0]
    robot.run(12.0 - (node.t - t_last))             # the rest of the 12 s: refused, the robot still
    refused = body.counters["rejected epuck/pose off_arena"]
    assert refused >= 12.0 / 0.025 - 2
    assert len([w for w in node.logger.warnings if "off_arena" in w]) <= 3       # one per 5 s, not one per pose
    assert body.state() is None
    robot.offset = None                             # the camera sees the robot again: the learner goes on
    robot.run(1.0)
    assert body.state() == where
    body.execute(STAY)
    assert robot.run(10.0, until=lambda: polled(body, results)) and body.observed


def test_an_action_whose_camera_goes_dark_at_its_start_ends_where_odometry_last_put_the_robot(body_and_robot):
    node, body, robot = body_and_robot
    body.execute(FORWARD)
    t0, results = node.t, []
    assert robot.run(POSE_TIMEOUT + 1.0, camera=False, until=lambda: polled(body, results))
    assert node.t - t0 == pytest.approx(POSE_TIMEOUT, abs=0.1)
    assert results[-1] == WORLD.pose_to_state(*robot.pose) and not body.observed


def test_a_short_loss_pauses_the_action_and_does_not_end_it(body_and_robot):
    node, body, robot = body_and_robot
    body.execute(FORWARD)
    robot.run(0.3)
    results = []
    assert not robot.run(POSE_TIMEOUT - 1.0, camera=False, until=lambda: polled(body, results))
    assert body.busy
    assert robot.run(10.0, until=lambda: polled(body, results))
    assert results[-1] == WORLD.state(1, 2, 0) and body.observed


def test_an_action_asked_on_the_margin_outside_every_cell_ends_at_once_where_it_was_asked(body_and_robot):
    node, body, robot = body_and_robot
    robot.pose[:] = [-0.05, 0.18, 0.0]              # carried onto the black frame: accepted, in no cell
    robot.run(0.1)
    assert body.state() is None
    body.execute(STAY)
    results = []
    assert robot.run(0.5, until=lambda: polled(body, results))
    assert results[-1] == WORLD.state(1, 1, 0) and not body.observed
    assert body.counters["actions not started"] == 1


def test_execute_before_the_robot_was_ever_localised_is_an_error():
    body = ArenaBody(FakeNode(), WORLD)
    with pytest.raises(RuntimeError, match="ever localised"):
        body.execute(STAY)


class Respawn:
    """A sim/respawn that answers at once with ``time``."""

    def __init__(self, time):
        self.srv_name, self.time = "sim/respawn", time

    def service_is_ready(self):
        return True

    def call_async(self, _request):
        reply = type("Reply", (), {"success": True, "message": f'{{"time": {self.time}}}'})
        return type("Future", (), {"done": lambda _: True, "result": lambda _: reply})()


@pytest.mark.parametrize("time", ["NaN", "1e300", "-1e300"])
def test_a_respawn_reply_with_an_impossible_time_does_not_keep_the_robot_unlocalised(time):
    node = FakeNode()
    node.create_client = lambda *_: Respawn(time)
    body = ArenaBody(node, WORLD, respawn_service="sim/respawn")
    robot = Robot(node, *WORLD.state_pose(WORLD.state(2, 2, 1)))
    robot.run(0.5)
    body.reset()
    assert robot.run(2.0, until=lambda: body.state() is not None)
    assert body.state() == WORLD.state(2, 2, 1) and body.counters["respawns"] == 1


def test_a_refused_pose_or_odometry_keeps_the_body_running_and_is_counted(body_and_robot):
    node, body, robot = body_and_robot
    node.subs["epuck/pose"](pose_msg(math.nan, 0.1))
    node.subs["odom"](odom_msg(1e300, 0.0))
    assert body.counters["rejected epuck/pose not_finite"] == 1
    assert body.counters["rejected odom out_of_range"] == 1
    assert body.state() == WORLD.state(1, 1, 0)


# ---------------------------------------------------------------- fuzz: only InputError comes out
floats = st.floats(allow_nan=True, allow_infinity=True) | st.sampled_from([0.0, 1.0, -1.0, 1e-300, 1e300, 0.05])


def only_refusals(check, *args):
    try:
        return check(*args)
    except InputError as exc:
        assert exc.reason and str(exc)
        return None


@pytest.mark.slow
@FUZZ
@given(st.tuples(*[floats] * 6))
def test_fuzz_cmd_vel(values):
    msg = Twist()
    (msg.linear.x, msg.linear.y, msg.linear.z, msg.angular.x, msg.angular.y, msg.angular.z) = values
    got = only_refusals(inputs.check_twist, msg)
    if got is not None:
        assert abs(got.v) <= TOP_SPEED and abs(got.w) <= TOP_TURN
        assert all(math.isfinite(s) for s in wheel_speeds(*got))


@pytest.mark.slow
@FUZZ
@given(st.tuples(*[floats] * 7), st.sampled_from(["arena", "odom", ""]), st.integers(-2**31, 2**31 - 1),
       st.integers(0, 2**32 - 1))
def test_fuzz_poses_and_odometry(values, frame, sec, nanosec):
    msg = pose_msg(0.0, 0.0, frame=frame)
    p, q = msg.pose.position, msg.pose.orientation
    p.x, p.y, p.z, q.x, q.y, q.z, q.w = values
    msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
    got = only_refusals(inputs.check_arena_pose, msg, BOUNDS)
    if got is not None:
        assert BOUNDS.contains(got.x, got.y) and all(math.isfinite(v) for v in got)
    odom = Odometry(header=msg.header)
    odom.pose.pose = msg.pose
    got = only_refusals(inputs.check_odometry, odom)
    if got is not None:
        assert all(math.isfinite(v) for v in got)


@pytest.mark.slow
@FUZZ
@given(st.lists(floats, min_size=9, max_size=9), st.integers(0, 2**32 - 1), st.integers(0, 2**32 - 1),
       st.booleans())
def test_fuzz_camera_info(k, width, height, near_the_real_one):
    if near_the_real_one:                           # perturb a good K, so that many pass some of the checks
        k = (CameraModel().K.ravel() * (1.0 + np.nan_to_num(np.array(k), posinf=0.0, neginf=0.0) % 1.0)).tolist()
    msg = CameraInfo(width=width, height=height)
    msg.k = k
    got = only_refusals(inputs.check_camera_info, msg)
    if got is not None:
        assert np.isfinite(got.K).all() and got.K[0, 0] > 0 and got.K[1, 1] > 0


@pytest.mark.slow
@FUZZ
@given(st.sampled_from(["rgb8", "bgr8", "mono8", "", "rgb8\x00"]), st.integers(0, 2**32 - 1),
       st.integers(0, 2**32 - 1), st.integers(0, 2**32 - 1), st.integers(0, 3000), st.booleans())
def test_fuzz_images(encoding, width, height, step, size, small):
    if small:                                       # sizes that can agree with the data
        width, height, step = width % 40, height % 40, step % 200
    msg = Image(width=width, height=height, encoding=encoding, step=step, data=bytes(size))
    got = only_refusals(inputs.check_image, msg, inputs.Intrinsics(np.eye(3), 20, 10))
    if got is not None:
        assert got.shape == (10, 20, 3)
