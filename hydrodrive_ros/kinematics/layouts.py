"""Rigid-body kinematics of the tractor layouts: body twist <-> signed wheel speeds + steering.

Every layout is a rigid body at a given steering state (wheel angles or frame joint angle):
wheel i sits at r_i = (x_i, y_i) in base_link (x forward, y left) and rolls along the
heading delta_i. Without slip its contact point moves with the body,

    v_i = (vx - wz * y_i,  vy + wz * x_i)                      (v + omega x r_i)

so the signed wheel speed is the component along its heading and the lateral one is zero:

    s_i = cos(delta_i) (vx - wz y_i) + sin(delta_i) (vy + wz x_i)          (rolling)
    0   = -sin(delta_i) (vx - wz y_i) + cos(delta_i) (vy + wz x_i)         (no side slip)

``forward`` picks the steering that makes the second line hold (a steered wheel turns to the
direction of v_i, |delta_i| <= 90 deg, driving backwards when v_i points rearwards: s_i = +-|v_i|);
``inverse`` solves the 2n equations for (vx, vy, wz) by least squares (odometry), the no-side-slip
rows weighted by ``side_slip_weight``: the kinematic model's assumption that a tyre does not slide
sideways is held (nearly) exactly, and wheel speeds that disagree with the steering are taken as
longitudinal slip. The heading then follows the steering geometry, not the difference of noisy
wheel speeds; with weight 1 both kinds of slip count alike.

Layouts: four-wheel independent steering (the paper's prototype), front-axle Ackermann and the
articulated frame; geometry from ``KinematicsParams``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hydrodrive_ros.parameters import KinematicsParams

STANDSTILL_M_S = 1e-6  # a wheel slower than this keeps its previous steering angle


@dataclass(frozen=True)
class Twist:
    """Body twist in base_link: vx, vy (m/s), wz (rad/s, counter-clockwise)."""

    vx: float = 0.0
    vy: float = 0.0
    wz: float = 0.0

    def scaled(self, factor: float) -> Twist:
        return Twist(self.vx * factor, self.vy * factor, self.wz * factor)

    def turn_scaled(self, factor: float) -> Twist:
        """The turning part (vy, wz) scaled, vx kept: a larger turn radius on the same speed."""
        return Twist(self.vx, self.vy * factor, self.wz * factor)

    def as_array(self) -> np.ndarray:
        return np.array([self.vx, self.vy, self.wz])

    def is_finite(self) -> bool:
        return all(math.isfinite(x) for x in (self.vx, self.vy, self.wz))


@dataclass(frozen=True)
class RigidWheels:
    """Wheel positions (n, 2) m in base_link and rolling headings (n,) rad at one steering state."""

    positions: np.ndarray
    headings: np.ndarray


@dataclass(frozen=True)
class WheelCommand:
    """Signed wheel speeds (m/s, in ``Layout.wheel_names`` order), steering joint positions (rad,
    ``Layout.steering_names`` order) and the twist they realise."""

    speeds: np.ndarray
    steering: np.ndarray
    twist: Twist


def contact_velocities(twist: Twist, positions: np.ndarray) -> np.ndarray:
    """v + omega x r_i for every wheel: (n, 2) m/s."""
    x, y = positions[:, 0], positions[:, 1]
    return np.column_stack([twist.vx - twist.wz * y, twist.vy + twist.wz * x])


def rolling_speeds(twist: Twist, wheels: RigidWheels) -> np.ndarray:
    """s_i: component of v + omega x r_i along each wheel's heading (m/s)."""
    v = contact_velocities(twist, wheels.positions)
    return np.cos(wheels.headings) * v[:, 0] + np.sin(wheels.headings) * v[:, 1]


def rolling_matrix(wheels: RigidWheels, side_slip_weight: float = 1.0) -> np.ndarray:
    """The 2n x 3 matrix A of the rolling and (weighted) no-side-slip equations, A @ (vx, vy, wz) = (s, 0)."""
    x, y = wheels.positions[:, 0], wheels.positions[:, 1]
    c, s = np.cos(wheels.headings), np.sin(wheels.headings)
    along = np.column_stack([c, s, -c * y + s * x])
    lateral = np.column_stack([-s, c, s * y + c * x]) * side_slip_weight
    return np.vstack([along, lateral])


def body_twist(speeds: np.ndarray, wheels: RigidWheels, side_slip_weight: float = 1.0) -> Twist:
    """Least-squares body twist from signed wheel speeds s_i (m/s) at a steering state."""
    speeds = np.asarray(speeds, dtype=float)
    rhs = np.concatenate([speeds, np.zeros(len(speeds))])
    solution = np.linalg.lstsq(rolling_matrix(wheels, side_slip_weight), rhs, rcond=None)[0]
    return Twist(*(float(v) for v in solution))


def steer_towards(velocity: np.ndarray, previous: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Heading (rad, within (-90, 90] deg) and signed speed (m/s) of wheels moving at ``velocity`` (n, 2).

    A wheel whose velocity points rearwards drives backwards; a standing wheel keeps ``previous``.
    """
    speed = np.hypot(velocity[:, 0], velocity[:, 1])
    angle = np.arctan2(velocity[:, 1], velocity[:, 0])
    backwards = np.abs(angle) > math.pi / 2 + 1e-12
    angle = np.where(backwards, angle - math.pi * np.sign(angle), angle)
    signed = np.where(backwards, -speed, speed)
    standing = speed < STANDSTILL_M_S
    return np.where(standing, previous, angle), np.where(standing, 0.0, signed)


class Layout:
    """Common part of the layouts: names, inverse by least squares, steering limit."""

    wheel_names: tuple[str, ...]
    steering_names: tuple[str, ...]
    steering_limit: float  # rad, largest |steering joint position|
    turns_on_the_spot: bool = True  # vx = 0 with wz != 0 is a motion of the layout
    side_slip_weight: float = 1.0  # weight of the no-side-slip rows in ``inverse``

    def rigid(self, steering: np.ndarray) -> RigidWheels:
        """Wheel positions and headings at the steering joint positions ``steering`` (rad)."""
        raise NotImplementedError

    def admissible(self, twist: Twist) -> Twist:
        """The twist without the components the layout cannot produce (vy for non-holonomic layouts)."""
        return twist

    def forward(self, twist: Twist, previous: np.ndarray | None = None) -> WheelCommand:
        """Signed wheel speeds and steering for ``twist``; ``previous`` steering is kept where undefined."""
        raise NotImplementedError

    def inverse(self, speeds: np.ndarray, steering: np.ndarray) -> Twist:
        """Body twist from signed wheel speeds (m/s) at steering (rad), least squares."""
        return body_twist(speeds, self.rigid(np.asarray(steering, dtype=float)), self.side_slip_weight)

    def twist_matrix(self, steering: np.ndarray) -> np.ndarray:
        """The 3 x n matrix M of ``inverse`` at this steering: (vx, vy, wz) = M s. Fixed while the
        steering is, so a caller stepping often (plant_sim's true pose at 100 Hz) computes it once."""
        a = rolling_matrix(self.rigid(np.asarray(steering, dtype=float)), self.side_slip_weight)
        return np.linalg.pinv(a)[:, : len(self.wheel_names)]

    def _previous(self, previous: np.ndarray | None) -> np.ndarray:
        return np.zeros(len(self.steering_names)) if previous is None else np.asarray(previous, dtype=float)


class FourWheelSteering(Layout):
    """Four wheels, each steered and driven: any (vx, vy, wz); wheel i at |v + omega x r_i| along its angle."""

    def __init__(self, params: KinematicsParams) -> None:
        half_l, tf, tr = params.wheelbase_m / 2, params.track_front_m / 2, params.track_rear_m / 2
        self.positions = np.array([[half_l, tf], [half_l, -tf], [-half_l, tr], [-half_l, -tr]])
        self.wheel_names = tuple(params.corner_wheels)
        self.steering_names = tuple(f"{w}_steering" for w in self.wheel_names)
        self.steering_limit = params.max_steering_angle_rad

    def rigid(self, steering: np.ndarray) -> RigidWheels:
        return RigidWheels(self.positions, np.asarray(steering, dtype=float))

    def forward(self, twist: Twist, previous: np.ndarray | None = None) -> WheelCommand:
        angle, speed = steer_towards(contact_velocities(twist, self.positions), self._previous(previous))
        return WheelCommand(speed, angle, twist)


class Ackermann(Layout):
    """Front axle steered (Ackermann), rear axle fixed; base_link at the rear axle centre, so vy = 0.

    Front wheel angles tan(delta) = wz L / (vx -+ wz t_f/2); no turning on the spot.
    """

    turns_on_the_spot = False

    def __init__(self, params: KinematicsParams) -> None:
        length, tf, tr = params.wheelbase_m, params.track_front_m / 2, params.track_rear_m / 2
        self.positions = np.array([[length, tf], [length, -tf], [0.0, tr], [0.0, -tr]])
        self.wheel_names = tuple(params.corner_wheels)
        self.steering_names = tuple(f"{w}_steering" for w in self.wheel_names[:2])
        self.steering_limit = params.max_steering_angle_rad

    def rigid(self, steering: np.ndarray) -> RigidWheels:
        return RigidWheels(self.positions, np.concatenate([np.asarray(steering, dtype=float), [0.0, 0.0]]))

    def admissible(self, twist: Twist) -> Twist:
        return Twist(twist.vx, 0.0, twist.wz)

    def forward(self, twist: Twist, previous: np.ndarray | None = None) -> WheelCommand:
        twist = self.admissible(twist)
        angle, _ = steer_towards(contact_velocities(twist, self.positions[:2]), self._previous(previous))
        speeds = rolling_speeds(twist, self.rigid(angle))
        return WheelCommand(speeds, angle, twist)


class Articulated(Layout):
    """Two frames joined by a vertical joint, each with a fixed axle; base_link at the front axle centre.

    Steady turn at joint angle gamma (positive: front frame turned left): the front axle centre runs
    on radius R_f = (L_f cos gamma + L_r) / sin gamma, so for curvature k = wz / vx

        gamma = atan(k L_f) + asin(k L_r / sqrt(1 + (k L_f)^2)).

    The rear axle centre sits at (-L_f - L_r cos gamma, L_r sin gamma), its wheels roll along -gamma.
    """

    turns_on_the_spot = False

    def __init__(self, params: KinematicsParams) -> None:
        self.front, self.rear, self.half_track = params.front_length_m, params.rear_length_m, params.track_front_m / 2
        self.wheel_names = tuple(params.corner_wheels)
        self.steering_names = ("articulation",)
        self.steering_limit = params.max_joint_angle_rad

    def joint_angle(self, curvature: float) -> float:
        """gamma (rad) of the steady turn with curvature ``curvature`` (1/m) of the front axle centre."""
        k = curvature
        ratio = k * self.rear / math.sqrt(1.0 + (k * self.front) ** 2)
        return math.atan(k * self.front) + math.asin(max(-1.0, min(1.0, ratio)))

    def rigid(self, steering: np.ndarray) -> RigidWheels:
        gamma = float(np.asarray(steering, dtype=float).reshape(-1)[0])
        c, s, h = math.cos(gamma), math.sin(gamma), self.half_track
        rear = np.array([-self.front - self.rear * c, self.rear * s])
        left = np.array([s, c]) * h  # the rear axle's left direction in base_link
        positions = np.array([[0.0, h], [0.0, -h], rear + left, rear - left])
        return RigidWheels(positions, np.array([0.0, 0.0, -gamma, -gamma]))

    def admissible(self, twist: Twist) -> Twist:
        return Twist(twist.vx, 0.0, twist.wz)

    def forward(self, twist: Twist, previous: np.ndarray | None = None) -> WheelCommand:
        twist = self.admissible(twist)
        if abs(twist.vx) < STANDSTILL_M_S:
            # No steady turn on the spot: keep the joint (the limits stop such a twist first).
            gamma = float(self._previous(previous)[0])
        else:
            gamma = self.joint_angle(twist.wz / twist.vx)
        steering = np.array([gamma])
        return WheelCommand(rolling_speeds(twist, self.rigid(steering)), steering, twist)


LAYOUT_CLASSES: dict[str, type[Layout]] = {
    "four_wheel_steering": FourWheelSteering, "ackermann": Ackermann, "articulated": Articulated}


def make_layout(params: KinematicsParams) -> Layout:
    """The layout named by ``params.layout``, with its side-slip weight."""
    layout = LAYOUT_CLASSES[params.layout](params)
    layout.side_slip_weight = params.side_slip_weight
    return layout
