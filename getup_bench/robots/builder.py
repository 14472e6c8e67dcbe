"""Build a parametric kid-size humanoid (:class:`RobotParams`) as a MuJoCo model with MjSpec.

The model has primitive collision geometry only (boxes and capsules, 12 geoms plus the floor; 14 with
the optional hip-yaw capsules), a free joint on the trunk, MuJoCo position servos, and the canonical
names of :mod:`getup_bench.robots.robot`.
At qpos0 (all hinges 0) it stands upright with the soles on the floor.
"""

from __future__ import annotations

from dataclasses import replace

import mujoco
import numpy as np

from getup_bench.robots.params import CANONICAL_AXES, Box, Dof, Link, RobotParams, Vec3
from getup_bench.robots.robot import Robot

# DoFs whose right actuator takes the opposite ctrl for the mirror pose (see params module doc).
OPPOSITE_CTRL_DOFS: frozenset[str] = frozenset({"shoulder_roll"})
MIN_MASS = 1e-4  # kg, floor for links that carry a joint
MIN_INERTIA = 1e-8  # kg m^2
FLOOR_FRICTION = (1.0, 0.005, 0.0001)
SIDES = (("left", 1.0), ("right", -1.0))
BODY_RGBA = (0.7, 0.7, 0.72, 1.0)
SIDE_RGBA = {"left": (0.35, 0.55, 0.85, 1.0), "right": (0.85, 0.45, 0.35, 1.0)}


def _mirror(v: Vec3, sy: float) -> list[float]:
    return [v[0], sy * v[1], v[2]]


def _add_link(parent: mujoco.MjsBody, name: str, link: Link, sy: float) -> mujoco.MjsBody:
    body = parent.add_body(name=name, pos=_mirror(link.pos, sy))
    body.explicitinertial = True
    body.mass = max(link.mass, MIN_MASS)
    body.ipos = _mirror(link.com, sy)
    body.inertia = [max(i, MIN_INERTIA) for i in link.inertia]
    return body


def _merge(a: Link, b: Link) -> Link:
    """Link ``a`` with link ``b`` (anchored at ``a.pos + b.pos``) welded to it."""
    m = a.mass + b.mass
    if m <= 0:
        return a
    ca, cb = np.asarray(a.com), np.asarray(b.pos) + np.asarray(b.com)
    c = (a.mass * ca + b.mass * cb) / m
    shift = lambda mass, d: mass * (d @ d - d * d)  # noqa: E731  (diagonal of the parallel-axis term)
    inertia = np.add(a.inertia, b.inertia) + shift(a.mass, ca - c) + shift(b.mass, cb - c)
    return Link(a.pos, m, tuple(c), tuple(inertia))


def _limited(flag: bool) -> mujoco.mjtLimited:
    return mujoco.mjtLimited.mjLIMITED_TRUE if flag else mujoco.mjtLimited.mjLIMITED_FALSE


def _add_joint(spec: mujoco.MjSpec, body: mujoco.MjsBody, name: str, kind: str, dof: Dof, sy: float) -> None:
    """Hinge ``name`` of DoF ``kind`` + its position servo; for sy = -1 the mirror image of the left one."""
    ax = np.asarray(dof.axis or CANONICAL_AXES[kind], float)
    ctrl, rng = np.asarray(dof.ctrlrange, float), dof.range
    servo = dof.servo
    if sy < 0:
        ax = ax * np.array([-1.0, 1.0, -1.0])  # mirror image of an axial vector
        if kind in OPPOSITE_CTRL_DOFS:
            ax, ctrl = -ax, -ctrl[::-1]
            rng = None if rng is None else (-rng[1], -rng[0])
    joint = body.add_joint(
        name=name,
        type=mujoco.mjtJoint.mjJNT_HINGE,
        axis=ax.tolist(),
        damping=servo.damping,
        armature=servo.armature,
        frictionloss=servo.frictionloss,
    )
    joint.limited = _limited(rng is not None)
    if rng is not None:
        joint.range = list(rng)
    act = spec.add_actuator(name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
    act.set_to_position(kp=servo.kp, kv=servo.kv)
    act.ctrlrange = ctrl.tolist()
    act.ctrllimited = _limited(dof.ctrllimited)
    act.forcerange = list(servo.forcerange)
    act.forcelimited = _limited(servo.forcelimited)


def _capsule(body: mujoco.MjsBody, name: str, start, end, radius: float, rgba) -> None:
    start, end = np.asarray(start, float), np.asarray(end, float)
    if np.linalg.norm(end - start) < 1e-3:
        kw = {"type": mujoco.mjtGeom.mjGEOM_SPHERE, "pos": start.tolist()}
    else:
        kw = {"type": mujoco.mjtGeom.mjGEOM_CAPSULE, "fromto": [*start, *end]}
    body.add_geom(name=name, size=[radius, 0, 0], rgba=rgba, **kw)


def _box(body, name: str, box: Box, offset: Vec3, sy: float, rgba, pitch: float = 0.0) -> None:
    """``box`` at ``offset + Ry(pitch) @ center``, pitched by ``pitch`` (both mirrored for sy = -1)."""
    pos = np.asarray(_mirror(offset, sy)) + _pitch(pitch) @ _mirror(box.center, sy)
    quat = [np.cos(pitch / 2), 0.0, np.sin(pitch / 2), 0.0]
    body.add_geom(
        name=name, type=mujoco.mjtGeom.mjGEOM_BOX, size=list(box.half), pos=pos.tolist(), quat=quat, rgba=rgba
    )


def standing_height(p: RobotParams) -> float:
    """Height of the trunk frame above the floor at qpos0 (the foot boxes resting on it)."""
    legs = sum(link.pos[2] for link in (p.hip_yaw, p.hip_roll, p.thigh, p.shank, p.ankle, p.foot))
    signs = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)])
    corners = (np.asarray(p.foot_box.center) + signs * p.foot_box.half) @ _pitch(p.sole_pitch).T
    return -legs - p.sole[2] - float(corners[:, 2].min())


def _pitch(angle: float) -> np.ndarray:
    """Rotation about +y."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def build_spec(p: RobotParams) -> mujoco.MjSpec:
    """The MjSpec of robot ``p`` with floor and light (not yet standardized)."""
    spec = mujoco.MjSpec()
    spec.modelname = p.name
    spec.compiler.degree = False
    opt = spec.option
    opt.timestep, opt.iterations = 0.002, 100
    opt.integrator = mujoco.mjtIntegrator.mjINT_EULER
    opt.cone = mujoco.mjtCone.mjCONE_PYRAMIDAL
    world = spec.worldbody
    world.add_geom(
        name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.05], friction=list(FLOOR_FRICTION)
    )
    world.add_light(name="light", pos=[0, 0, 3], dir=[0, 0, -1], type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL)

    trunk = _add_link(world, "trunk", replace(p.trunk, pos=(0.0, 0.0, standing_height(p))), 1.0)
    trunk.add_freejoint(name="root")
    trunk.add_site(name="trunk", pos=list(p.trunk_site))
    trunk.add_site(name="imu", pos=list(p.imu_site))
    _box(trunk, "trunk", p.trunk_box, (0.0, 0.0, 0.0), 1.0, BODY_RGBA)
    spec.add_sensor(
        name="gyro", type=mujoco.mjtSensor.mjSENS_GYRO, objtype=mujoco.mjtObj.mjOBJ_SITE, objname="imu"
    )
    spec.add_sensor(
        name="accelerometer",
        type=mujoco.mjtSensor.mjSENS_ACCELEROMETER,
        objtype=mujoco.mjtObj.mjOBJ_SITE,
        objname="imu",
    )
    d = p.dofs
    for side, sy in SIDES:
        rgba = SIDE_RGBA[side]

        def link(parent, lname: str, kind: str, data: Link | None = None, _side=side, _sy=sy):
            body = _add_link(parent, f"{_side}_{lname}", data or getattr(p, lname), _sy)
            if (dof := getattr(d, kind)) is not None:
                _add_joint(spec, body, f"{_side}_{kind}", kind, dof, _sy)
            return body

        # leg
        hip_yaw = link(trunk, "hip_yaw", "hip_yaw")
        if (cap := p.hip_yaw_capsule) is not None:
            _capsule(
                hip_yaw, f"{side}_hip_yaw", _mirror(cap.start, sy), _mirror(cap.end, sy), cap.radius, rgba
            )
        hip = link(hip_yaw, "hip_roll", "hip_roll")
        thigh = link(hip, "thigh", "hip_pitch")
        _capsule(thigh, f"{side}_thigh", (0, 0, 0), _mirror(p.shank.pos, sy), p.thigh_radius, rgba)
        shank = link(thigh, "shank", "knee")
        _capsule(shank, f"{side}_shank", (0, 0, 0), _mirror(p.ankle.pos, sy), p.shank_radius, rgba)
        foot = link(link(shank, "ankle", "ankle_pitch"), "foot", "ankle_roll")
        foot.add_site(name=f"{side}_foot", pos=_mirror(p.sole, sy))
        _box(foot, f"{side}_foot", p.foot_box, p.sole, sy, rgba, p.sole_pitch)
        # arm
        if d.shoulder_roll is not None:
            upper = link(link(trunk, "shoulder", "shoulder_pitch"), "upper_arm", "shoulder_roll")
            ua_start = (0.0, 0.0, 0.0)
        else:  # upper arm welded to the shoulder link
            upper = link(trunk, "shoulder", "shoulder_pitch", data=_merge(p.shoulder, p.upper_arm))
            ua_start = p.upper_arm.pos
        elbow = tuple(np.add(ua_start, p.forearm.pos))  # in the frame of the body carrying the upper arm
        _capsule(
            upper, f"{side}_upper_arm", _mirror(ua_start, sy), _mirror(elbow, sy), p.upper_arm_radius, rgba
        )
        forearm = link(upper, "forearm", "elbow", data=replace(p.forearm, pos=elbow))
        hand = np.asarray(p.hand, float)
        tip = hand * (1.0 - p.forearm_radius / max(np.linalg.norm(hand), 1e-9))  # capsule reaches the hand
        _capsule(forearm, f"{side}_forearm", (0, 0, 0), _mirror(tuple(tip), sy), p.forearm_radius, rgba)
        forearm.add_site(name=f"{side}_hand", pos=_mirror(p.hand, sy))
        # adjacent links that overlap at the joints
        spec.add_exclude(bodyname1="trunk", bodyname2=f"{side}_thigh")
        spec.add_exclude(bodyname1="trunk", bodyname2=upper.name)
        spec.add_exclude(bodyname1=f"{side}_shank", bodyname2=f"{side}_foot")
    # head
    neck = _add_link(trunk, "neck", p.neck, 1.0)
    if d.head_yaw is not None:
        _add_joint(spec, neck, "head_yaw", "head_yaw", d.head_yaw, 1.0)
    head = _add_link(neck, "head", p.head, 1.0)
    if d.head_pitch is not None:
        _add_joint(spec, head, "head_pitch", "head_pitch", d.head_pitch, 1.0)
    head.add_site(name="head", pos=list(p.camera))
    _box(head, "head", p.head_box, (0.0, 0.0, 0.0), 1.0, BODY_RGBA)
    spec.add_exclude(bodyname1="trunk", bodyname2="head")
    for g in spec.geoms:
        g.contype, g.conaffinity = 1, 1
    return spec


def build_robot(p: RobotParams, name: str | None = None, source: str = "builtin") -> Robot:
    """Build, standardize and compile robot ``p``."""
    return Robot.from_spec(build_spec(p), name=name or p.name, source=source, metadata={"params": p})
