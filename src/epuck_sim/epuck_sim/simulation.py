"""The e-puck in its arena: pybullet physics, stepper-motor odometry, overhead camera.

Plain Python (no rclpy): the ``sim`` node publishes what this class computes,
and tests and benchmarks drive it directly.

- Physics: pybullet in DIRECT mode (no screen) at ``physics_rate`` Hz; the
  e-puck URDF (``urdf/epuck.urdf``) at its real dimensions on a flat floor,
  driven by velocity motors on its two wheels.
- Differential drive: ``command(v, w)`` sets the wheel speeds
  ``ω_l,r = (v ∓ w·L/2) / r``, scaled together so neither exceeds the top
  speed (the curvature is kept, as the e-puck's firmware does). A command
  beyond ``|v| ≤ 0.13 m/s``, ``|w| ≤ 4.9 rad/s`` (or not finite) is refused
  (:func:`irldc_ros.epuck.inputs.check_velocity`).
- Wheel slip: the wheels' real speed is the commanded one times
  ``1 + wheel_slip · n``, with ``n`` a unit Ornstein-Uhlenbeck process of
  correlation time ``slip_time`` per wheel.
- Odometry: the e-puck has stepper motors and counts steps, not wheel
  rotation, so odometry integrates the *commanded* wheel speeds with the
  nominal radius and separation; slip and contact make it drift from the
  ground truth as a real e-puck's does.
- Camera: a pinhole camera ``camera_height`` above the arena centre, looking
  straight down with image-up = +y, rendered by pybullet's TinyRenderer.
  The floor cells are thin coloured tiles inside a black frame. TinyRenderer
  costs ~60 ms for a full 640×480 frame, so the static floor is rendered
  once and each frame re-renders only a window around the robot, through an
  off-centre frustum that samples exactly the full frame's pixels (tested
  pixel for pixel against ``render(full=True)``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pybullet

from irldc_ros.epuck.inputs import check_velocity
from irldc_ros.epuck.robot import TOP_SPEED, WHEEL_RADIUS, WHEEL_SEPARATION

FRAME_WIDTH = 0.03           # m, black frame around the arena (the tracker's calibration target)
FLOOR_COLOURS = {            # rgb of the floor features
    "white": (1.0, 1.0, 1.0), "green": (0.15, 0.65, 0.2), "blue": (0.15, 0.3, 0.9),
    "gray": (0.5, 0.5, 0.5), "red": (0.9, 0.1, 0.1),
}


class Pose2D(NamedTuple):
    x: float
    y: float
    yaw: float


class Odometry(NamedTuple):
    x: float
    y: float
    yaw: float
    v: float         # m/s, forward
    w: float         # rad/s, counter-clockwise


@dataclass(frozen=True)
class CameraModel:
    """A pinhole camera ``camera_height`` from the arena centre, looking at it: ``K`` from the vertical field of view.

    ``tilt_deg``: the optical axis this far from the vertical, the camera moved off the centre towards
    ``tilt_azimuth_deg`` (from the arena's x axis) at the same distance from the centre; image-up stays
    as near +y as the tilt allows. ``k1``: the lens's radial distortion (plumb-bob ``D = [k1, 0, 0, 0, 0]``),
    applied to the rendered image by :class:`epuck_sim.webcam.Webcam`.
    """
    width: int = 640
    height: int = 480
    fov_deg: float = 46.0            # vertical
    camera_height: float = 1.0       # m from the arena centre (above it when not tilted)
    near: float = 0.1
    far: float = 2.0
    tilt_deg: float = 0.0
    tilt_azimuth_deg: float = -90.0  # the camera moved towards -y: it looks a little "up" the image
    k1: float = 0.0

    @property
    def D(self):
        return np.array([self.k1, 0.0, 0.0, 0.0, 0.0])

    def eye(self, target):
        """The camera's position (m) looking at ``target`` ``(x, y)`` on the floor."""
        tilt, az = math.radians(self.tilt_deg), math.radians(self.tilt_azimuth_deg)
        d = self.camera_height
        return np.array([target[0] + d * math.sin(tilt) * math.cos(az),
                         target[1] + d * math.sin(tilt) * math.sin(az), d * math.cos(tilt)])

    def extrinsics(self, target):
        """``(R, t)``: arena → camera in OpenCV's convention (x right, y down, z along the optical axis)."""
        eye = self.eye(target)
        forward = np.array([target[0], target[1], 0.0]) - eye
        forward /= np.linalg.norm(forward)
        right = np.cross(forward, [0.0, 1.0, 0.0])
        right /= np.linalg.norm(right)
        R = np.array([right, np.cross(forward, right), forward])
        return R, -R @ eye

    def project(self, target, points):
        """Arena points ``(N, 3)`` → ideal (undistorted) pixels ``(N, 2)``."""
        R, t = self.extrinsics(target)
        cam = np.asarray(points, np.float64) @ R.T + t
        uv = cam @ self.K.T
        return uv[:, :2] / uv[:, 2:3]

    @property
    def K(self):
        f = (self.height / 2.0) / math.tan(math.radians(self.fov_deg) / 2.0)
        # In OpenCV's convention (pixel centres at integers, v down), TinyRenderer samples the
        # optical axis at (w/2, h/2 - 1): it samples pixels at a corner, in an image drawn
        # bottom-up. Measured on rendered frames: the arena's corners land where this K puts them.
        return np.array([[f, 0.0, self.width / 2.0], [0.0, f, self.height / 2.0 - 1.0], [0.0, 0.0, 1.0]])


def urdf_path():
    """The e-puck URDF: the source tree's copy beside this package, else share/epuck_sim's."""
    local = Path(__file__).resolve().parents[1] / "urdf" / "epuck.urdf"
    if local.is_file():
        return local
    from ament_index_python.packages import get_package_share_directory
    return Path(get_package_share_directory("epuck_sim")) / "urdf" / "epuck.urdf"


def wheel_speeds(v, w, *, radius=WHEEL_RADIUS, separation=WHEEL_SEPARATION, top_speed=TOP_SPEED):
    """Commanded ``(ω_left, ω_right)`` rad/s for a body twist, both scaled under the top speed."""
    left, right = (v - w * separation / 2.0) / radius, (v + w * separation / 2.0) / radius
    limit = top_speed / radius
    scale = max(abs(left), abs(right), limit) / limit
    return left / scale, right / scale


class ArenaSim:
    """One e-puck in one arena (:class:`irldc_core.domains.arena.ArenaWorld`)."""

    def __init__(self, world, *, pose=None, physics_rate=240.0, camera=CameraModel(), wheel_slip=0.05,
                 slip_time=0.5, seed=0):
        if physics_rate < 60:
            raise ValueError(f"physics_rate: at least 60 Hz keeps the wheel contact stable, got {physics_rate}")
        if wheel_slip < 0:
            raise ValueError(f"wheel_slip: must be ≥ 0, got {wheel_slip}")
        self.world = world
        self.camera = camera
        self.dt = 1.0 / float(physics_rate)
        self._step_ns = Fraction(10**9) / Fraction(float(physics_rate))   # exact: no drift, no rounding back
        self.steps = 0
        self.wheel_slip, self.slip_time = float(wheel_slip), float(slip_time)
        self.rng = np.random.default_rng(seed)
        self._slip = np.zeros(2)
        self._cmd = (0.0, 0.0)
        self.client = pybullet.connect(pybullet.DIRECT)
        try:
            self._build()
        except pybullet.error:
            pybullet.disconnect(self.client)
            raise
        if pose is None:
            pose = world.state_pose(world.sample_start(self.rng))
        self.place(*pose)

    # ---- scene
    def _build(self):
        c = self.client
        pybullet.setGravity(0, 0, -9.81, physicsClientId=c)
        pybullet.setTimeStep(self.dt, physicsClientId=c)
        plane = pybullet.createCollisionShape(pybullet.GEOM_PLANE, physicsClientId=c)
        self.floor = pybullet.createMultiBody(0, plane, physicsClientId=c)
        pybullet.changeDynamics(self.floor, -1, lateralFriction=1.0, physicsClientId=c)
        # pybullet draws a body without a visual shape from its collision shape; a transparent
        # plane is skipped by TinyRenderer (a visible one costs ~100 ms a frame).
        pybullet.changeVisualShape(self.floor, -1, rgbaColor=[0, 0, 0, 0], physicsClientId=c)
        w, s = self.world, self.world.cell_size
        for row in range(w.rows):
            for col in range(w.cols):
                colour = FLOOR_COLOURS.get(w.spec.cell(row, col), (0.8, 0.6, 0.2))
                self._tile((col + 0.5) * s, (row + 0.5) * s, s / 2, s / 2, (*colour, 1.0))
        f = FRAME_WIDTH
        black = (0.02, 0.02, 0.02, 1.0)
        self._tile(w.width / 2, -f / 2, w.width / 2 + f, f / 2, black)
        self._tile(w.width / 2, w.height + f / 2, w.width / 2 + f, f / 2, black)
        self._tile(-f / 2, w.height / 2, f / 2, w.height / 2, black)
        self._tile(w.width + f / 2, w.height / 2, f / 2, w.height / 2, black)
        # Exact cylinders: by default pybullet turns them into polygonal hulls, and a polygonal
        # wheel rocks the robot from facet to facet.
        self.robot = pybullet.loadURDF(str(urdf_path()), [0, 0, -10.0],      # out of view until placed
                                       flags=pybullet.URDF_USE_IMPLICIT_CYLINDER, physicsClientId=c)
        names = {pybullet.getJointInfo(self.robot, j, physicsClientId=c)[1].decode(): j
                 for j in range(pybullet.getNumJoints(self.robot, physicsClientId=c))}
        self.wheels = [names["left_wheel_joint"], names["right_wheel_joint"]]
        self._inertial = pybullet.getDynamicsInfo(self.robot, -1, physicsClientId=c)[3]
        for j in self.wheels:
            pybullet.changeDynamics(self.robot, j, lateralFriction=1.0, physicsClientId=c)
        for name in ("front_slider_joint", "rear_slider_joint"):
            pybullet.changeDynamics(self.robot, names[name], lateralFriction=0.0, rollingFriction=0.0,
                                    spinningFriction=0.0, physicsClientId=c)
        self.target = (w.width / 2, w.height / 2)
        self._view = pybullet.computeViewMatrix(self.camera.eye(self.target).tolist(), [*self.target, 0], [0, 1, 0],
                                                physicsClientId=c)
        cam = self.camera
        self._projection = pybullet.computeProjectionMatrixFOV(cam.fov_deg, cam.width / cam.height, cam.near,
                                                               cam.far, physicsClientId=c)
        self._background = self._render_window(0, 0, cam.width, cam.height)    # the floor, no robot

    def _tile(self, x, y, hx, hy, rgba):
        shape = pybullet.createVisualShape(pybullet.GEOM_BOX, halfExtents=[hx, hy, 0.0005], rgbaColor=rgba,
                                           physicsClientId=self.client)
        pybullet.createMultiBody(0, baseVisualShapeIndex=shape, basePosition=[x, y, -0.0005],
                                 physicsClientId=self.client)

    # ---- control and stepping
    def place(self, x, y, yaw):
        """Put the robot at rest at a pose (frame ``arena``); odometry restarts at zero."""
        q = pybullet.getQuaternionFromEuler([0, 0, yaw])
        com, _ = pybullet.multiplyTransforms([x, y, WHEEL_RADIUS + 0.0005], q, self._inertial, [0, 0, 0, 1])
        pybullet.resetBasePositionAndOrientation(self.robot, com, q, physicsClientId=self.client)
        pybullet.resetBaseVelocity(self.robot, [0, 0, 0], [0, 0, 0], physicsClientId=self.client)
        self.command(0.0, 0.0)
        self._odom = np.zeros(3)
        self._odom_twist = (0.0, 0.0)

    def command(self, v, w):
        """The latest ``cmd_vel``: forward speed (m/s) and turn rate (rad/s).

        :class:`~irldc_ros.epuck.inputs.InputError` beyond the e-puck's limits
        (:func:`~irldc_ros.epuck.inputs.check_velocity`); the previous command then holds.
        """
        self._cmd = wheel_speeds(*check_velocity(v, w))

    def step(self, duration):
        """Advance the simulation by ``duration`` seconds (whole physics steps)."""
        n = max(1, int(round(duration / self.dt)))
        c, dt = self.client, self.dt
        decay = math.exp(-dt / self.slip_time) if self.slip_time > 0 else 0.0
        spread = math.sqrt(1.0 - decay * decay)
        cmd = np.array(self._cmd)
        for _ in range(n):
            self._slip = decay * self._slip + spread * self.rng.standard_normal(2)
            actual = cmd * (1.0 + self.wheel_slip * self._slip)
            pybullet.setJointMotorControlArray(self.robot, self.wheels, pybullet.VELOCITY_CONTROL,
                                               targetVelocities=actual.tolist(), forces=[0.02, 0.02],
                                               physicsClientId=c)
            pybullet.stepSimulation(physicsClientId=c)
            self._integrate_odometry(cmd, dt)
            self.steps += 1

    @property
    def time_ns(self):
        """Simulated time in integer nanoseconds (whole physics steps; the stamps are made from it)."""
        return int(self.steps * self._step_ns)

    @property
    def time(self):
        """Simulated time, s."""
        return self.time_ns * 1e-9

    def _integrate_odometry(self, cmd, dt):
        left, right = cmd * WHEEL_RADIUS
        v, w = (left + right) / 2.0, (right - left) / WHEEL_SEPARATION
        yaw = self._odom[2] + w * dt / 2.0          # midpoint rule
        self._odom += (v * math.cos(yaw) * dt, v * math.sin(yaw) * dt, w * dt)
        self._odom[2] = math.atan2(math.sin(self._odom[2]), math.cos(self._odom[2]))
        self._odom_twist = (v, w)

    # ---- sensors
    def ground_truth(self) -> Pose2D:
        com, q = pybullet.getBasePositionAndOrientation(self.robot, physicsClientId=self.client)
        # pybullet reports the centre of mass; the pose is the base link frame (midway between the wheels).
        pos, _ = pybullet.multiplyTransforms(com, q, *pybullet.invertTransform(self._inertial, [0, 0, 0, 1]))
        yaw = pybullet.getEulerFromQuaternion(q)[2]
        return Pose2D(pos[0], pos[1], yaw)

    def odometry(self) -> Odometry:
        """Dead reckoning in frame ``odom`` (zero where the robot was last placed)."""
        return Odometry(*map(float, self._odom), *map(float, self._odom_twist))

    def render(self, *, full=False):
        """The overhead camera image: ``(height, width, 3)`` uint8 RGB.

        The floor comes from the cached background and only the window around the robot is
        rendered again; ``full=True`` renders the whole frame (the same pixels, ~15x slower).
        """
        cam = self.camera
        if full:
            return self._render_window(0, 0, cam.width, cam.height)
        x, y, _ = self.ground_truth()
        r = 0.05                                                    # body radius 35 mm + margin
        box = [(x + dx, y + dy, z) for dx in (-r, r) for dy in (-r, r) for z in (0.0, 0.06)]
        uv = cam.project(self.target, box)
        c0, r0 = np.maximum(0, np.floor(uv.min(axis=0)).astype(int) - 4)
        c1, r1 = np.ceil(uv.max(axis=0)).astype(int) + 4
        c1, r1 = min(cam.width, c1), min(cam.height, r1)
        image = self._background.copy()
        if c1 > c0 and r1 > r0:
            image[r0:r1, c0:c1] = self._render_window(c0, r0, c1 - c0, r1 - r0)
        return image

    def _render_window(self, c0, r0, width, height):
        """Pixels ``[r0, r0+height) × [c0, c0+width)`` of the full frame, through an off-centre frustum."""
        cam = self.camera
        top = cam.near * math.tan(math.radians(cam.fov_deg) / 2.0)
        right = top * cam.width / cam.height
        projection = pybullet.computeProjectionMatrix(
            -right + 2 * right * c0 / cam.width, -right + 2 * right * (c0 + width) / cam.width,
            top - 2 * top * (r0 + height) / cam.height, top - 2 * top * r0 / cam.height, cam.near, cam.far,
            physicsClientId=self.client)
        _, _, rgba, _, _ = pybullet.getCameraImage(
            width, height, self._view, projection, renderer=pybullet.ER_TINY_RENDERER,
            shadow=0, lightDirection=[0, 0, 1], lightColor=[1, 1, 1], lightAmbientCoeff=0.6,
            lightDiffuseCoeff=0.4, lightSpecularCoeff=0.0, flags=pybullet.ER_NO_SEGMENTATION_MASK,
            physicsClientId=self.client)
        return np.ascontiguousarray(np.reshape(rgba, (height, width, 4))[:, :, :3], dtype=np.uint8)

    def close(self):
        if self.client is not None:
            pybullet.disconnect(self.client)
            self.client = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
