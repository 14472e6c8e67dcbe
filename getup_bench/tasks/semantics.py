"""Task semantics: observation, reward, termination and success, written once.

Every function takes arrays of one namespace (numpy on CPU, torch on GPU) with a leading batch
dimension and is pure. :data:`V1` is the paper's task, equal step for step to the released
environment (docs/task-v1.md); :data:`V0` is the first, deprecated version whose observation
timing differs from it (docs/task-v0.md); :data:`V2` is v1 with a morphology-fair reward
(docs/task-v2.md).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import array_api_compat.numpy as _numpy_namespace
import numpy as np
from array_api_compat import array_namespace as _array_namespace

from getup_bench.robots.robot import BLOCK_SLICES
from getup_bench.tasks.registry import EPISODE_STEPS


@dataclass(frozen=True)
class Semantics:
    """The constants and timing choices of one task version (defaults: v0)."""

    version: str = "v0"
    timestep: float = 0.002
    substeps: int = 25  # control period 0.05 s
    control_dt: float = 0.05
    vmax: float = 2 * math.pi  # action bound, rad/s
    max_steps: int = 100  # 5 s episodes
    qdot_lag_substeps: int = 14  # q̇ = (q_now - q 14 substeps earlier) / 0.030 (upstream)
    qdot_divisor: float = 0.030
    delay_substeps: int = 24  # trunk rpy and head height are 48 ms old
    # Observation timing (v1 follows the released code):
    q_after_step: bool = False  # q from qpos after the last integration (v0: jointpos sensor, 2 ms earlier)
    gyro_delayed: bool = True  # v0: gyro 48 ms old like the trunk angles; v1: the current reading
    obs_previous_action: bool = False  # v1: obs holds the action before the one just applied
    time_to_stand_lag: float = 0.0  # v1: upstream's clock reads one substep behind (s)
    released_heights: bool = False  # v1: the seven robots' success heights from the released table
    time_ratio_range: tuple[float, float] = (0.98, 1.02)  # scales the per-step target clip
    up_target: float = 0.99990  # deg2rad(57.29) m, the same for every robot
    pitch_gate_height: float = 0.4
    terminate_pitch: float = math.radians(135.0)
    terminate_gyro: float = 7.5  # rad/s about the trunk pitch axis
    success_band: float = 0.20  # |h - H| / H < 20 % at the last step
    below_feet_sentinel: float = -10.0
    # Reward: "uhg" (the released code's, absolute metres) or "fair" (v2, relative to H)
    reward: str = "uhg"
    fair_height_weight: float = 2.0  # v2: weight of the relative-height term
    fair_height_sigma: float = 0.2  # v2: its width, as a fraction of H
    fair_gate: float = 0.5  # v2: the upright term needs h >= 0.5 H
    # "fair" reward: weight and width (fraction of H) of a head-over-feet term on the horizontal
    # distance between the head and the feet midpoint (0: no such term)
    fair_balance_weight: float = 0.0
    fair_balance_sigma: float = 0.2

    @property
    def balance_term(self) -> bool:
        """Whether the reward has the head-over-feet term (and so reads ``head_over_feet``)."""
        return self.reward == "fair" and bool(self.fair_balance_weight)

    @property
    def taps(self) -> tuple[int, ...]:
        """1-based substeps at which the backend records the sensor block (delayed, lagged, final).

        A sensor block recorded at substep k reads the state after k - 1 integrations; with
        ``q_after_step`` the lagged joint angles are those after ``substeps - lag`` integrations.
        """
        s = self.substeps
        lagged = s - self.qdot_lag_substeps + (1 if self.q_after_step else 0)
        return (s - self.delay_substeps, lagged, s)


SemanticsV0 = Semantics  # the name of earlier releases

V0 = Semantics()
V1 = Semantics(
    version="v1",
    max_steps=EPISODE_STEPS["v1"],
    q_after_step=True,
    gyro_delayed=False,
    obs_previous_action=True,
    time_to_stand_lag=0.002,
    released_heights=True,
    up_target=math.radians(57.29),  # v0 rounded it to 0.99990 (2e-6 per step)
)
V2 = dataclasses.replace(V1, version="v2", reward="fair")
VERSIONS: dict[str, Semantics] = {s.version: s for s in (V0, V1, V2)}


# The released code's nominal standing head heights (m) of the seven robots, which its success
# band uses; the models' own heights differ by -1.9 % (nugus) to +1.7 % (bez2).
RELEASED_HEAD_HEIGHTS: dict[str, float] = {
    "bez1": 0.48083660868911876,
    "op3_rot": 0.49199,
    "bez2": 0.54,
    "bez3": 0.62,
    "sigmaban": 0.67,
    "wolfgang": 0.7673033792122936,
    "nugus": 0.8086855785416924,
}


def nominal_head_height(robot, sem: Semantics) -> float:
    """The standing head height H of ``robot`` that success (and v2's reward) measures against:
    the released table for the seven robots (built-in or official) where ``sem`` says so, else
    the model's own (``Robot.nominal_head_height``)."""
    name = robot.base_name
    if sem.released_heights and robot.source in ("builtin", "uhg") and name in RELEASED_HEAD_HEIGHTS:
        return RELEASED_HEAD_HEIGHTS[name]
    return float(robot.nominal_head_height)


def semantics_of(version: str) -> Semantics:
    """The semantics of task version ``version`` ("v0", "v1", "v2")."""
    if version not in VERSIONS:
        raise ValueError(f"unknown task semantics {version!r}; choose one of {', '.join(VERSIONS)}")
    return VERSIONS[version]


def array_namespace(x):
    """The array namespace of ``x``; numpy arrays take a fast path (this runs ~15 times a step)."""
    return _numpy_namespace if type(x) is np.ndarray else _array_namespace(x)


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
    block: object = field(repr=False)

    @property
    def head_over_feet(self):
        """Horizontal distance from the head to the feet midpoint (m), computed when read."""
        b, block = BLOCK_SLICES, self.block
        feet_xy = 0.5 * (block[:, b["left_foot_pos"]][:, :2] + block[:, b["right_foot_pos"]][:, :2])
        return array_namespace(block).linalg.vector_norm(block[:, b["head_pos"]][:, :2] - feet_xy, axis=-1)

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
            block=block,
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


def observation(q, q_lagged, ctrl, trunk_quat, gyro, h, prev_action, imu_rotation, sem=V0):
    """The 27-D observation (docs/task-v1.md), float32.

    ``q``, ``q_lagged``: pitch joint angles now and ``qdot_lag_substeps`` earlier; ``trunk_quat``,
    ``gyro``, ``h``: the trunk orientation, gyro and head height the version observes (delayed or
    current); ``prev_action``: the action shown in the last five entries.
    """
    xp = array_namespace(ctrl)
    rpy, gyro = observed_rpy_gyro(trunk_quat, gyro, imu_rotation)
    qdot = (q - q_lagged) / sem.qdot_divisor
    obs = xp.concat([q, qdot, ctrl, rpy, gyro, h[:, None], prev_action], axis=-1)
    return xp.astype(obs, xp.float32)


def reward(
    h, pitch, action, prev_action, self_contact, nominal_head_height=None, sem=V0, head_over_feet=None
):
    """The reward of ``sem.reward`` from the true (unoffset, undelayed) state.

    ``"uhg"`` (v0, v1): the released code's five terms, the height ones in absolute metres;
    ``"fair"`` (v2): the height term and the upright gate relative to the robot's nominal head
    height ``nominal_head_height`` (docs/task-v2.md). ``h``: :func:`head_height`, ``pitch``:
    :func:`trunk_pitch`, ``self_contact``: the contact block of the benchmark sensors,
    ``head_over_feet``: :attr:`Readings.head_over_feet` (read only by a balance term).
    """
    xp = array_namespace(action)
    if sem.reward == "fair":
        rel = h / nominal_head_height
        up = sem.fair_height_weight * xp.exp(-0.5 * ((rel - 1.0) / sem.fair_height_sigma) ** 2)
        gate = rel >= sem.fair_gate
    else:
        up = xp.exp(-10.0 * (h - sem.up_target) ** 2)
        gate = h >= sem.pitch_gate_height
    upright = xp.where(gate, xp.exp(-10.0 * pitch**2), xp.zeros_like(h))
    effort = 0.1 * xp.exp(-xp.linalg.vector_norm(action, axis=-1))
    smooth = 0.05 * xp.exp(-xp.linalg.vector_norm(action - prev_action, axis=-1))
    collision = 0.1 * xp.exp(-self_contact_force(self_contact))
    total = up + upright + effort + smooth + collision
    if sem.balance_term:
        offset = head_over_feet / (sem.fair_balance_sigma * nominal_head_height)
        total = total + sem.fair_balance_weight * xp.exp(-0.5 * offset**2)
    return total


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
