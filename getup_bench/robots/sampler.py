"""Procedural morphologies: blends of the seven built-in robots with multiplicative noise.

A sample takes random convex weights over 2-3 built-in robots and blends every number of their
:class:`RobotParams` (discrete choices, such as having a shoulder_roll DoF, come from the heaviest-weighted
robot), then scales lengths and masses by a global factor and per-link jitter. Inertias follow
mass·length² and servo torques (kp, kv, force limits, damping, frictionloss) follow mass·length, so that a
sample stands like its parents. Heights are kept within about 0.4-0.9 m and masses within 2-9 kg.
"""

from __future__ import annotations

import dataclasses
import hashlib

import mujoco
import numpy as np

from getup_bench.robots.builder import build_spec, standing_height
from getup_bench.robots.params import BUILTIN_PARAMS, CANONICAL_AXES, Box, Dof, Dofs, Link, RobotParams, Servo

HEAD_HEIGHT_RANGE = (0.4, 0.9)  # m, head (camera) above the soles
MASS_RANGE = (2.0, 9.0)  # kg
LENGTH_SCALE = (0.85, 1.15)
MASS_SCALE = (0.85, 1.15)
JITTER = 0.06  # per-link relative noise on lengths and masses
LEG_LINKS = ("hip_yaw", "hip_roll", "thigh", "shank", "ankle", "foot")
ARM_LINKS = ("shoulder", "upper_arm", "forearm")
ALL_LINKS = ("trunk", *LEG_LINKS, *ARM_LINKS, "neck", "head")


def head_height(p: RobotParams) -> float:
    """Standing head height (head site above the soles) at qpos0."""
    return standing_height(p) + p.neck.pos[2] + p.head.pos[2] + p.camera[2]


def total_mass(p: RobotParams) -> float:
    """Total mass in kg."""
    sides = sum(getattr(p, n).mass for n in (*LEG_LINKS, *ARM_LINKS))
    return p.trunk.mass + 2 * sides + p.neck.mass + p.head.mass


def _blend(items: list, w: np.ndarray, dom: int):
    """Weighted blend of equal-typed values; discrete values (and None) come from ``items[dom]``."""
    first = items[dom]
    if first is None or isinstance(first, (bool, str)):
        return first
    if dataclasses.is_dataclass(first):
        out = {}
        for f in dataclasses.fields(first):
            vals = [getattr(x, f.name) for x in items]
            if isinstance(first, Dofs):
                vals = [_axis_filled(v, f.name) for v in vals]
            out[f.name] = _blend_optional(vals, w, dom)
        return type(first)(**out)
    if isinstance(first, tuple):
        return tuple(float(v) for v in np.tensordot(w, np.asarray(items, float), axes=1))
    return float(np.dot(w, np.asarray(items, float)))


def _blend_optional(vals: list, w: np.ndarray, dom: int):
    if vals[dom] is None:
        return None
    keep = [i for i, v in enumerate(vals) if v is not None]
    wk = w[keep] / w[keep].sum()
    return _blend([vals[i] for i in keep], wk, keep.index(dom))


def _axis_filled(dof: Dof | None, name: str) -> Dof | None:
    if dof is None or dof.axis is not None:
        return dof
    return dataclasses.replace(dof, axis=CANONICAL_AXES[name])


def _scale(v, s: float):
    return tuple(s * x for x in v)


def _scale_link(link: Link, ls: float, ms: float) -> Link:
    return Link(
        _scale(link.pos, ls), link.mass * ms, _scale(link.com, ls), _scale(link.inertia, ms * ls * ls)
    )


def _scale_box(box: Box, ls: float) -> Box:
    return Box(_scale(box.center, ls), _scale(box.half, ls))


def _scale_servo(s: Servo, torque: float) -> Servo:
    return dataclasses.replace(
        s,
        kp=s.kp * torque,
        kv=s.kv * torque,
        forcerange=_scale(s.forcerange, torque),
        damping=s.damping * torque,
        frictionloss=s.frictionloss * torque,
    )


def _scaled(p: RobotParams, ls: float, ms: float, rng: np.random.Generator | None = None) -> RobotParams:
    """``p`` with lengths x ``ls`` and masses x ``ms``; with ``rng``, each link jittered as well."""
    noise = (lambda: 1 + JITTER * rng.uniform(-1, 1)) if rng is not None else (lambda: 1.0)
    jl = {n: ls * noise() for n in ALL_LINKS}
    jm = {n: ms * noise() for n in ALL_LINKS}
    links = {n: _scale_link(getattr(p, n), jl[n], jm[n]) for n in ALL_LINKS}
    new = dataclasses.replace(
        p,
        **links,
        sole=_scale(p.sole, jl["foot"]),
        hand=_scale(p.hand, jl["forearm"]),
        camera=_scale(p.camera, jl["head"]),
        trunk_site=_scale(p.trunk_site, jl["trunk"]),
        imu_site=_scale(p.imu_site, jl["trunk"]),
        trunk_box=_scale_box(p.trunk_box, jl["trunk"]),
        foot_box=_scale_box(p.foot_box, jl["foot"]),
        head_box=_scale_box(p.head_box, jl["head"]),
        thigh_radius=p.thigh_radius * jl["thigh"],
        shank_radius=p.shank_radius * jl["shank"],
        upper_arm_radius=p.upper_arm_radius * jl["upper_arm"],
        forearm_radius=p.forearm_radius * jl["forearm"],
    )
    torque = total_mass(new) / total_mass(p) * head_height(new) / head_height(p)
    dofs = {
        f.name: None
        if (d := getattr(p.dofs, f.name)) is None
        else dataclasses.replace(d, servo=_scale_servo(d.servo, torque))
        for f in dataclasses.fields(Dofs)
    }
    return dataclasses.replace(new, dofs=Dofs(**dofs))


_RADII = {
    "thigh": "thigh_radius",
    "shank": "shank_radius",
    "upper_arm": "upper_arm_radius",
    "forearm": "forearm_radius",
}
_BOXES = {"trunk": "trunk_box", "foot": "foot_box", "head": "head_box"}


def _shrunk(p: RobotParams, geom: str, factor: float) -> RobotParams:
    part = geom.removeprefix("left_").removeprefix("right_")
    if part in _RADII:
        return dataclasses.replace(p, **{_RADII[part]: getattr(p, _RADII[part]) * factor})
    box = getattr(p, _BOXES[part])
    half = (box.half[0], box.half[1] * factor, box.half[2])  # narrower in y, outer edge kept
    center = (box.center[0], box.center[1] + np.sign(box.center[1]) * (box.half[1] - half[1]), box.center[2])
    return dataclasses.replace(p, **{_BOXES[part]: Box(center if part == "foot" else box.center, half)})


def _clear_self_contacts(p: RobotParams, max_iter: int = 30) -> RobotParams:
    """Narrow the collision shapes that touch each other at qpos0 (blends can bring limbs together)."""
    for _ in range(max_iter):
        m = build_spec(p).compile()
        d = mujoco.MjData(m)
        mujoco.mj_forward(m, d)
        c = d.contact[: d.ncon]
        touching = {
            m.geom(g).name for a, b in zip(c.geom1, c.geom2, strict=True) if 0 not in (a, b) for g in (a, b)
        }
        if not touching:
            return p
        for geom in sorted(touching):
            p = _shrunk(p, geom, 0.85)
    raise RuntimeError(f"could not separate the collision shapes of {p.name} at qpos0")


def sample_morphology(rng: np.random.Generator) -> RobotParams:
    """A random kid-size humanoid between (and around) the seven built-ins, named ``sampled-<hash8>``."""
    names = list(BUILTIN_PARAMS)
    k = int(rng.integers(2, 4))
    picked = rng.choice(len(names), size=k, replace=False)
    w = rng.dirichlet(np.ones(k))
    base = _blend([BUILTIN_PARAMS[names[i]] for i in picked], w, int(np.argmax(w)))
    base = _scaled(base, 1.0, 1.0, rng)
    h, m = head_height(base), total_mass(base)
    ls = float(np.clip(rng.uniform(*LENGTH_SCALE) * h, *HEAD_HEIGHT_RANGE) / h)
    ms = float(np.clip(rng.uniform(*MASS_SCALE) * m, *MASS_RANGE) / m)
    p = _clear_self_contacts(_scaled(base, ls, ms))
    digest = hashlib.sha256(repr(dataclasses.replace(p, name="")).encode()).hexdigest()[:8]
    return dataclasses.replace(p, name=f"sampled-{digest}")
