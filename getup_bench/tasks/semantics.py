"""Task semantics v0: observation, reward, termination and success, written once.

Every function takes arrays of one namespace (numpy on CPU, torch on GPU) with a leading batch
dimension and is pure. Constants follow the paper's released code (../shared/reference/uhg-spec.md
§3–§9); deliberate differences are documented in docs/task-v0.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import array_api_compat.numpy as _numpy_namespace
import numpy as np
from array_api_compat import array_namespace as _array_namespace

from getup_bench.robots.robot import BLOCK_SLICES


@dataclass(frozen=True)
class SemanticsV0:
    version: str = "v0"
    timestep: float = 0.002
    substeps: int = 25  # control period 0.05 s
    control_dt: float = 0.05
    vmax: float = 2 * math.pi  # action bound, rad/s
    max_steps: int = 100  # 5 s episodes
    qdot_lag_substeps: int = 14  # q̇ = (q_now - q 14 substeps earlier) / 0.030 (upstream)
    qdot_divisor: float = 0.030
    delay_substeps: int = 24  # trunk rpy, gyro, head height are 48 ms old
    time_ratio_range: tuple[float, float] = (0.98, 1.02)  # scales the per-step target clip
    up_target: float = 0.99990  # deg2rad(57.29) m, the same for every robot
    pitch_gate_height: float = 0.4
    terminate_pitch: float = math.radians(135.0)
    terminate_gyro: float = 7.5  # rad/s about the trunk pitch axis
    success_band: float = 0.20  # |h - H| / H < 20 % at the last step
    below_feet_sentinel: float = -10.0

    @property
    def taps(self) -> tuple[int, ...]:
        """1-based substeps at which the backend records the sensor block (delayed, lagged, final)."""
        s = self.substeps
        return (s - self.delay_substeps, s - self.qdot_lag_substeps, s)


def array_namespace(x):
    """The array namespace of ``x``; numpy arrays take a fast path (this runs ~15 times a step)."""
    return _numpy_namespace if type(x) is np.ndarray else _array_namespace(x)


V0 = SemanticsV0()
OBS_DIM = 27
ACT_DIM = 5


@dataclass
class Readings:
    """Named views into a (N, BLOCK_SIZE) benchmark sensor block."""

    trunk_quat: object
    gyro: object
    head_z: object
    feet_z: object
    q: object
    self_contact: object

    @classmethod
    def parse(cls, block) -> Readings:
        b = BLOCK_SLICES
        feet = 0.5 * (block[:, b["left_foot_pos"]][:, 2] + block[:, b["right_foot_pos"]][:, 2])
        return cls(
            trunk_quat=block[:, b["trunk_quat"]],
            gyro=block[:, b["gyro"]],
            head_z=block[:, b["head_pos"]][:, 2],
            feet_z=feet,
            q=block[:, b["q"]],
            self_contact=block[:, b["self_contact"]],
        )


def quat_to_mat(quat):
    """(N, 4) wxyz unit quaternions to (N, 3, 3) rotation matrices."""
    xp = array_namespace(quat)
    w, x, y, z = quat[:, 0], quat[:, 1], quat[:, 2], quat[:, 3]
    flat = [
        1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
        2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
        2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y),
    ]  # fmt: skip
    return xp.reshape(xp.stack(flat, axis=-1), (-1, 3, 3))


def euler_to_mat(rpy):
    """(N, 3) roll/pitch/yaw (intrinsic z-y-x) to rotation matrices; used for IMU offsets."""
    xp = array_namespace(rpy)
    cr, sr = xp.cos(rpy[:, 0]), xp.sin(rpy[:, 0])
    cp, sp = xp.cos(rpy[:, 1]), xp.sin(rpy[:, 1])
    cy, sy = xp.cos(rpy[:, 2]), xp.sin(rpy[:, 2])
    flat = [
        cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr,
        sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr,
        -sp, cp * sr, cp * cr,
    ]  # fmt: skip
    return xp.reshape(xp.stack(flat, axis=-1), (-1, 3, 3))


def trunk_rpy(mat):
    """Upstream's (non-Euler) trunk angles from a rotation matrix: roll, pitch (>0 prone), yaw."""
    xp = array_namespace(mat)
    roll = xp.atan2(mat[:, 2, 1], mat[:, 2, 2])
    pitch = -xp.atan2(mat[:, 2, 0], mat[:, 2, 2])
    yaw = xp.atan2(mat[:, 1, 0], mat[:, 0, 0])
    return xp.stack([roll, pitch, yaw], axis=-1)


def trunk_rpy_from_quat(quat):
    """:func:`trunk_rpy` of :func:`quat_to_mat`, computing only the five entries it reads."""
    xp = array_namespace(quat)
    w, x, y, z = quat[:, 0], quat[:, 1], quat[:, 2], quat[:, 3]
    r22 = 1 - 2 * (x * x + y * y)
    roll = xp.atan2(2 * (y * z + w * x), r22)
    pitch = -xp.atan2(2 * (x * z - w * y), r22)
    yaw = xp.atan2(2 * (x * y + w * z), 1 - 2 * (y * y + z * z))
    return xp.stack([roll, pitch, yaw], axis=-1)


def trunk_pitch(quat):
    """The pitch of :func:`trunk_rpy` straight from (N, 4) wxyz quaternions (reward, termination)."""
    xp = array_namespace(quat)
    w, x, y, z = quat[:, 0], quat[:, 1], quat[:, 2], quat[:, 3]
    return -xp.atan2(2 * (x * z - w * y), 1 - 2 * (x * x + y * y))


def head_height(head_z, feet_z, sem: SemanticsV0 = V0):
    xp = array_namespace(head_z)
    h = head_z - feet_z
    return xp.where(h < 0, xp.full_like(h, sem.below_feet_sentinel), h)


def self_contact_force(contact_block):
    """Sum over robot-robot contacts of the norm of the contact-frame force (upstream F_self)."""
    xp = array_namespace(contact_block)
    f = xp.reshape(contact_block, (contact_block.shape[0], -1, 3))
    return xp.sum(xp.linalg.vector_norm(f, axis=-1), axis=-1)


def observed_rpy_gyro(quat, gyro, imu_rotation):
    """The IMU's view: trunk angles and gyro, seen through a per-episode mounting offset if any
    (``imu_rotation``: :func:`euler_to_mat` of the offset angles, drawn once per episode)."""
    xp = array_namespace(quat)
    if imu_rotation is None:
        return trunk_rpy_from_quat(quat), gyro
    off = imu_rotation
    mat_obs = quat_to_mat(quat) @ off
    gyro_obs = xp.squeeze(xp.permute_dims(off, (0, 2, 1)) @ gyro[:, :, None], axis=-1)
    return trunk_rpy(mat_obs), gyro_obs


def observation(final: Readings, delayed: Readings, q_lagged, ctrl, prev_action, imu_rotation, sem=V0):
    """The 27-D observation (uhg-spec §4), float32."""
    xp = array_namespace(ctrl)
    rpy, gyro = observed_rpy_gyro(delayed.trunk_quat, delayed.gyro, imu_rotation)
    qdot = (final.q - q_lagged) / sem.qdot_divisor
    h = head_height(delayed.head_z, delayed.feet_z, sem)
    obs = xp.concat(
        [final.q, qdot, ctrl, rpy, gyro, h[:, None], prev_action],
        axis=-1,
    )
    return xp.astype(obs, xp.float32)


def reward(h, pitch, action, prev_action, self_contact, sem=V0):
    """Upstream's five reward terms (uhg-spec §5), from the true (unoffset, undelayed) state.

    ``h``: head height (:func:`head_height`), ``pitch``: :func:`trunk_pitch`, ``self_contact``: the
    contact block of the benchmark sensors.
    """
    xp = array_namespace(action)
    up = xp.exp(-10.0 * (h - sem.up_target) ** 2)
    upright = xp.where(h >= sem.pitch_gate_height, xp.exp(-10.0 * pitch**2), xp.zeros_like(h))
    effort = 0.1 * xp.exp(-xp.linalg.vector_norm(action, axis=-1))
    smooth = 0.05 * xp.exp(-xp.linalg.vector_norm(action - prev_action, axis=-1))
    collision = 0.1 * xp.exp(-self_contact_force(self_contact))
    return up + upright + effort + smooth + collision


def terminated(pitch, gyro, sem=V0):
    """|trunk pitch| > 135 deg or |pitch-axis gyro| > 7.5 rad/s (current values)."""
    xp = array_namespace(gyro)
    return (xp.abs(pitch) > sem.terminate_pitch) | (xp.abs(gyro[:, 1]) > sem.terminate_gyro)


def in_stand_band(h, nominal_head_height, sem=V0):
    """Head height within ±20 % of the robot's nominal standing head height."""
    xp = array_namespace(h)
    return xp.abs(h - nominal_head_height) / nominal_head_height < sem.success_band


def next_ctrl(ctrl, action, time_ratio, ctrl_low, ctrl_high, sem=V0):
    """Integrate the velocity action into new targets: clip per-step change, then to ctrl range."""
    xp = array_namespace(ctrl)
    step = sem.control_dt * sem.vmax * time_ratio[:, None]
    target = ctrl + action * sem.control_dt
    target = xp.clip(target, ctrl - step, ctrl + step)
    return xp.minimum(xp.maximum(target, ctrl_low), ctrl_high)
