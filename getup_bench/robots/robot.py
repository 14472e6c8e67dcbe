"""The canonical robot contract every model (built-in, official or user) satisfies.

A :class:`Robot` is a compiled, standardized MuJoCo model plus the indices the task layer needs.
Standardization (:func:`standardize_spec`) normalizes physics for all backends and appends a fixed
block of benchmark sensors (``gb_*``), so that every backend reads the same quantities in the same
layout for any morphology: ``Robot.block`` slices that block.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field

import mujoco
import numpy as np

# Order of the 5 controlled pitch DoFs in action and observation (upstream order: elbow first).
PITCH_DOFS: tuple[str, ...] = ("elbow", "shoulder_pitch", "hip_pitch", "knee", "ankle_pitch")
SIDES: tuple[str, ...] = ("left", "right")
LIMB_DOFS: tuple[str, ...] = (
    "shoulder_pitch",
    "elbow",
    "hip_yaw",
    "hip_roll",
    "hip_pitch",
    "knee",
    "ankle_pitch",
    "ankle_roll",
)
REQUIRED_ACTUATORS: tuple[str, ...] = tuple(f"{s}_{d}" for s in SIDES for d in LIMB_DOFS)
OPTIONAL_ACTUATORS: tuple[str, ...] = ("left_shoulder_roll", "right_shoulder_roll", "head_yaw", "head_pitch")
REQUIRED_SITES: tuple[str, ...] = ("trunk", "imu", "head", "left_foot", "right_foot")
REQUIRED_SENSORS: tuple[str, ...] = ("gyro", "accelerometer")
FLOOR_GEOM = "floor"

TIMESTEP = 0.002
SHOULDER_ROLL_HOLD = np.deg2rad(5.0)  # reset holds left -5 deg, right +5 deg (upstream)
SELF_CONTACT_SLOTS = 16  # contacts summed by the self-collision sensor (largest first)

# The benchmark sensor block, appended in this order to every standardized model.
# name -> (dimension, description)
BLOCK_LAYOUT: tuple[tuple[str, int], ...] = (
    ("trunk_quat", 4),
    ("gyro", 3),
    ("head_pos", 3),
    ("left_foot_pos", 3),
    ("right_foot_pos", 3),
    ("q", 5),  # left pitch joints in PITCH_DOFS order
    ("self_contact", 3 * SELF_CONTACT_SLOTS),
)
BLOCK_SLICES: dict[str, slice] = {}
_o = 0
for _name, _dim in BLOCK_LAYOUT:
    BLOCK_SLICES[_name] = slice(_o, _o + _dim)
    _o += _dim
BLOCK_SIZE = _o
del _o, _name, _dim


class RobotModelError(ValueError):
    """A model does not satisfy the canonical robot contract; the message lists every problem."""


def _names(spec_items) -> set[str]:
    return {item.name for item in spec_items if item.name}


def contract_problems(spec: mujoco.MjSpec) -> list[str]:
    """Every way ``spec`` misses the canonical contract (empty list when it complies)."""
    problems: list[str] = []
    actuators = _names(spec.actuators)
    sites = _names(spec.sites)
    sensors = {s.name: s for s in spec.sensors if s.name}
    geoms = _names(spec.geoms)
    missing_act = [a for a in REQUIRED_ACTUATORS if a not in actuators]
    if missing_act:
        problems.append("missing actuators: " + ", ".join(missing_act))
    missing_sites = [s for s in REQUIRED_SITES if s not in sites]
    if missing_sites:
        problems.append("missing sites: " + ", ".join(missing_sites))
    missing_sens = [s for s in REQUIRED_SENSORS if s not in sensors]
    if missing_sens:
        problems.append("missing sensors (on site 'imu'): " + ", ".join(missing_sens))
    if FLOOR_GEOM not in geoms:
        problems.append(f"missing floor plane geom named '{FLOOR_GEOM}'")
    for a in spec.actuators:
        if a.name in REQUIRED_ACTUATORS and a.trntype != mujoco.mjtTrn.mjTRN_JOINT:
            problems.append(f"actuator '{a.name}' must drive a joint")
    return problems


def standardize_spec(spec: mujoco.MjSpec, root_body: str | None = None) -> mujoco.MjSpec:
    """Normalize physics for every backend and append the benchmark sensor block (in place).

    Raises :class:`RobotModelError` listing every missing actuator, site, sensor or floor.
    """
    problems = contract_problems(spec)
    if problems:
        raise RobotModelError("model does not satisfy the robot contract:\n  - " + "\n  - ".join(problems))
    spec.option.timestep = TIMESTEP
    spec.option.noslip_iterations = 0  # MuJoCo-Warp has no noslip solver
    for s in [s for s in spec.sensors if s.name.startswith("gb_")]:
        spec.delete(s)
    if root_body is None:
        root_body = spec.worldbody.first_body().name
        if not root_body:
            raise RobotModelError("the robot's root body needs a name")
    add = spec.add_sensor
    site = mujoco.mjtObj.mjOBJ_SITE
    add(name="gb_trunk_quat", type=mujoco.mjtSensor.mjSENS_FRAMEQUAT, objtype=site, objname="trunk")
    add(name="gb_gyro", type=mujoco.mjtSensor.mjSENS_GYRO, objtype=site, objname="imu")
    for s in ("head", "left_foot", "right_foot"):
        add(name=f"gb_{s}_pos", type=mujoco.mjtSensor.mjSENS_FRAMEPOS, objtype=site, objname=s)
    joint_of = {a.name: a.target for a in spec.actuators}
    for dof in PITCH_DOFS:
        add(
            name=f"gb_q_{dof}",
            type=mujoco.mjtSensor.mjSENS_JOINTPOS,
            objtype=mujoco.mjtObj.mjOBJ_JOINT,
            objname=joint_of[f"left_{dof}"],
        )
    # Robot-robot contacts only (floor excluded): force in the contact frame, largest first.
    add(
        name="gb_self_contact",
        type=mujoco.mjtSensor.mjSENS_CONTACT,
        objtype=mujoco.mjtObj.mjOBJ_XBODY,
        objname=root_body,
        reftype=mujoco.mjtObj.mjOBJ_XBODY,
        refname=root_body,
        intprm=[2, 2, SELF_CONTACT_SLOTS],  # data=force (bit 1), reduce=maxforce (2), num
    )
    return spec


@dataclass(eq=False)
class Robot:
    """A compiled, standardized robot with the indices the task layer and backends use."""

    name: str
    source: str  # "builtin" | "uhg" | "user" | "sampled"
    xml: str  # the standardized MJCF (reproducible source of ``model``)
    model: mujoco.MjModel = field(repr=False)
    nominal_qpos: np.ndarray = field(repr=False)  # standing pose
    nominal_head_height: float = 0.0
    metadata: dict = field(default_factory=dict, repr=False)

    # Resolved in __post_init__
    pitch_actuators: np.ndarray = field(init=False, repr=False)  # (2, 5) left/right actuator ids
    pitch_qpos: np.ndarray = field(init=False, repr=False)  # (2, 5) qpos addresses
    pitch_dofs: np.ndarray = field(init=False, repr=False)  # (2, 5) dof addresses
    pitch_ctrlrange: np.ndarray = field(init=False, repr=False)  # (5, 2) of the LEFT actuators
    block_start: int = field(init=False, repr=False)  # offset of the benchmark block in sensordata
    floor_geom: int = field(init=False, repr=False)
    trunk_body: int = field(init=False, repr=False)

    def __post_init__(self) -> None:
        m = self.model
        aid = lambda n: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, n)  # noqa: E731
        self.pitch_actuators = np.array([[aid(f"{s}_{d}") for d in PITCH_DOFS] for s in SIDES])
        joints = m.actuator_trnid[self.pitch_actuators, 0]
        self.pitch_qpos = m.jnt_qposadr[joints]
        self.pitch_dofs = m.jnt_dofadr[joints]
        left = self.pitch_actuators[0]
        # Upstream clips the targets to the ctrlrange attribute whether or not MuJoCo enforces it
        # (bez3's servos are ctrllimited="false" but carry ranges: uhg-spec §3 step 3, §13). Only
        # an unlimited actuator without a range gets the joint's action range, ±pi.
        rng = m.actuator_ctrlrange[left].copy()
        no_range = (m.actuator_ctrllimited[left] == 0) & (rng[:, 0] >= rng[:, 1])
        rng[no_range] = (-np.pi, np.pi)
        self.pitch_ctrlrange = rng
        sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, "gb_trunk_quat")
        if sid < 0:
            raise RobotModelError(f"{self.name}: model was not standardized (no gb_* sensors)")
        self.block_start = int(m.sensor_adr[sid])
        if m.nsensordata - self.block_start != BLOCK_SIZE:
            raise RobotModelError(f"{self.name}: benchmark sensor block has the wrong size")
        self.floor_geom = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, FLOOR_GEOM)
        self.trunk_body = int(m.site_bodyid[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "trunk")])

    @classmethod
    def from_spec(
        cls,
        spec: mujoco.MjSpec,
        name: str,
        source: str,
        nominal_qpos: np.ndarray | None = None,
        root_body: str | None = None,
        metadata: dict | None = None,
    ) -> Robot:
        """Standardize, compile and bind ``spec``. ``nominal_qpos`` defaults to the model's qpos0."""
        standardize_spec(spec, root_body=root_body)
        model = spec.compile()
        xml = spec.to_xml()
        qpos = model.qpos0.copy() if nominal_qpos is None else np.asarray(nominal_qpos, float)
        height = float(head_height_at(model, qpos))
        return cls(name, source, xml, model, qpos, height, metadata or {})

    @property
    def base_name(self) -> str:
        """The robot's name without its asset-set prefix (``uhg:wolfgang`` -> ``wolfgang``): the name
        task specs and results use."""
        return self.name.split(":", 1)[-1]

    @property
    def nu(self) -> int:
        return self.model.nu

    @property
    def nq(self) -> int:
        return self.model.nq

    @property
    def total_mass(self) -> float:
        return float(self.model.body_subtreemass[0])

    @property
    def model_hash(self) -> str:
        """Content hash of the standardized MJCF and its binary assets (names what a bank ran on)."""
        h = hashlib.sha256(self.xml.encode())
        return h.hexdigest()[:16]

    def hold_ctrl(self) -> np.ndarray:
        """Reset targets of all actuators: the nominal pose, shoulder roll at -/+5 deg, clamped."""
        m = self.model
        ctrl = np.zeros(m.nu)
        for i in range(m.nu):
            ctrl[i] = self.nominal_qpos[m.jnt_qposadr[m.actuator_trnid[i, 0]]]
        for side, sign in (("left", -1.0), ("right", 1.0)):
            i = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, f"{side}_shoulder_roll")
            if i >= 0:
                ctrl[i] = sign * SHOULDER_ROLL_HOLD
        limited = m.actuator_ctrllimited == 1
        lo, hi = m.actuator_ctrlrange[:, 0], m.actuator_ctrlrange[:, 1]
        ctrl[limited] = np.clip(ctrl[limited], lo[limited], hi[limited])
        return ctrl


def head_height_formula(head_z, feet_z_mean, xp=np):
    """Upstream head height: head z minus the feet-midpoint z, -10 when the head is below the feet."""
    h = head_z - feet_z_mean
    return xp.where(h < 0, xp.full_like(h, -10.0), h)


def head_height_at(model: mujoco.MjModel, qpos: np.ndarray) -> float:
    """Head height (upstream formula) of ``model`` posed at ``qpos`` (kinematics only)."""
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    mujoco.mj_kinematics(model, data)
    sid = lambda n: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, n)  # noqa: E731
    head = data.site_xpos[sid("head"), 2]
    feet = 0.5 * (data.site_xpos[sid("left_foot"), 2] + data.site_xpos[sid("right_foot"), 2])
    return float(head_height_formula(np.array(head), np.array(feet)))
