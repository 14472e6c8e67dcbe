"""Derive the built-in robot parameters from the upstream UHG models (dev tool, not part of the package).

Reads ``../shared/robots/uhg/<robot>.xml`` at run time and prints the ``BUILTIN_PARAMS`` literals for
``getup_bench/robots/params.py``. Only figures (numbers) are carried over, never model text. The revised
models of ``BUILTIN_REVISIONS`` are not printed here (their comment there says where their figures
come from).

    .venv/bin/python tools/extract_figures.py > /tmp/params_literals.py
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import mujoco

UHG = Path(__file__).resolve().parents[1].parent / "shared" / "robots" / "uhg"


def load_upstream(robot: str) -> mujoco.MjModel:
    """Compile an upstream model; tiny meshes use shell inertia.

    A missing mesh file (the bez2 torso) is replaced by the placeholder box of robot-figures.json
    (x -70..50 mm, y +-70 mm, z -105..70 mm in the body frame).
    """
    spec = mujoco.MjSpec.from_file(str(UHG / f"{robot}.xml"))
    meshdir = UHG / (spec.compiler.meshdir or "")
    for mesh in list(spec.meshes):
        mesh.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL
        if not os.path.exists(meshdir / mesh.file):
            for g in [g for g in spec.geoms if g.meshname == mesh.name]:
                g.type, g.meshname = mujoco.mjtGeom.mjGEOM_BOX, ""
                g.size, g.pos, g.quat = [0.06, 0.07, 0.0875], [-0.01, 0.0, -0.0175], [1, 0, 0, 0]
            spec.delete(mesh)
    return spec.compile()


# ----------------------------------------------------------------------------------------------
import sys  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from getup_bench.robots.params import CANONICAL_AXES, Box, Dof, Dofs, Link, RobotParams, Servo  # noqa: E402

ROBOTS = ("bez1", "op3_rot", "bez2", "bez3", "sigmaban", "wolfgang", "nugus")
# link -> (upstream joint moving it, parent link)
LINKS = {
    "trunk": ("root", None),
    "hip_yaw": ("left_hip_yaw", "trunk"),
    "hip_roll": ("left_hip_roll", "hip_yaw"),
    "thigh": ("left_hip_pitch", "hip_roll"),
    "shank": ("left_knee", "thigh"),
    "ankle": ("left_ankle_pitch", "shank"),
    "foot": ("left_ankle_roll", "ankle"),
    "shoulder": ("left_shoulder_pitch", "trunk"),
    "upper_arm": ("left_shoulder_roll", "shoulder"),
    "forearm": ("left_elbow", "upper_arm"),
    "neck": ("head_yaw", "trunk"),
    "head": ("head_pitch", "neck"),
}
SERVOS: dict[Servo, str] = {}  # distinct servos -> literal name


def _r(x, n=5):
    return tuple(round(float(v), n) + 0.0 for v in x) if np.ndim(x) else round(float(x), n) + 0.0


def _geom_points(m, d, g):
    if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH:
        mid = m.geom_dataid[g]
        v = m.mesh_vert[m.mesh_vertadr[mid] : m.mesh_vertadr[mid] + m.mesh_vertnum[mid]]
    else:
        c, h = m.geom_aabb[g, :3], m.geom_aabb[g, 3:]
        v = c + h * np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)])
    return d.geom_xpos[g] + v @ d.geom_xmat[g].reshape(3, 3).T


def _segment_of(m):
    """Body id -> link name (None for right-side bodies, which are only used for mass)."""
    jname = {m.joint(j).name: j for j in range(m.njnt)}
    link_of_joint = {}
    for link, (jn, _) in LINKS.items():
        link_of_joint[jn] = link
        if jn.startswith("left_"):
            link_of_joint[jn.replace("left_", "right_")] = "R:" + link
    out = {}
    for b in range(1, m.nbody):
        c = b
        while m.body_jntnum[c] == 0:
            c = m.body_parentid[c]
        out[b] = link_of_joint[m.joint(m.body_jntadr[c]).name]
    assert set(jname) >= {"root"}
    return out


def _segment_distance(a0, a1, b0, b1, n: int = 64) -> float:
    t = np.linspace(0, 1, n)[:, None]
    pa, pb = a0 + t * (a1 - a0), b0 + t * (b1 - b0)
    return float(np.min(np.linalg.norm(pa[:, None] - pb[None], axis=-1)))


def _mass_props(m, d, bodies):
    mass = sum(m.body_mass[b] for b in bodies)
    com = sum(m.body_mass[b] * d.xipos[b] for b in bodies) / mass
    inertia = np.zeros((3, 3))
    for b in bodies:
        r = d.ximat[b].reshape(3, 3)
        dv = d.xipos[b] - com
        inertia += r @ np.diag(m.body_inertia[b]) @ r.T + m.body_mass[b] * (
            dv @ dv * np.eye(3) - np.outer(dv, dv)
        )
    return mass, com, inertia


def _dof(m, d, joint: str, canon: str, classes: dict[str, str], robot: str) -> Dof:
    j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, joint)
    a = next(i for i in range(m.nu) if m.actuator_trnid[i, 0] == j)
    axis = d.xaxis[j].copy()
    ctrl = m.actuator_ctrlrange[a].copy()
    rng = m.jnt_range[j].copy() if m.jnt_limited[j] else None
    canonical = np.array(CANONICAL_AXES[canon])
    if axis @ canonical < 0:  # flip to the canonical sign convention
        axis, ctrl = -axis, -ctrl[::-1]
        rng = None if rng is None else -rng[::-1]
    dof = m.jnt_dofadr[j]
    servo = Servo(
        kp=_r(m.actuator_gainprm[a, 0]),
        kv=_r(-m.actuator_biasprm[a, 2]),
        forcerange=_r(m.actuator_forcerange[a]),
        damping=_r(m.dof_damping[dof]),
        armature=_r(m.dof_armature[dof]),
        frictionloss=_r(m.dof_frictionloss[dof]),
        forcelimited=bool(m.actuator_forcelimited[a]),
    )
    if servo not in SERVOS:
        name = classes.get(joint, f"{robot}_servo").upper().replace("-", "_")
        if name in SERVOS.values():
            name = f"{name}_{robot.upper()}"
        SERVOS[servo] = name
    tilted = np.abs(axis - canonical).max() > 0.01
    return Dof(
        servo=servo,
        ctrlrange=_r(ctrl),
        axis=_r(axis, 4) if tilted else None,
        range=None if rng is None else _r(rng),
        ctrllimited=bool(m.actuator_ctrllimited[a]),
    )


def extract(robot: str) -> RobotParams:
    m = load_upstream(robot)
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    jid = lambda n: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n)  # noqa: E731
    sid = lambda n: d.site_xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, n)]  # noqa: E731
    has_roll = jid("left_shoulder_roll") >= 0
    origin = 0.5 * (d.xanchor[jid("left_hip_pitch")] + d.xanchor[jid("right_hip_pitch")])
    anchor = {"trunk": origin}
    for link, (jn, _) in LINKS.items():
        if link != "trunk":
            anchor[link] = d.xanchor[jid(jn)] if jid(jn) >= 0 else anchor[LINKS[link][1]]
    seg = _segment_of(m)
    if not has_roll:  # upper arm welded to the shoulder link
        seg = {
            b: ("shoulder" if s == "upper_arm" else "R:shoulder" if s == "R:upper_arm" else s)
            for b, s in seg.items()
        }
    # A foot whose roll axis is pitched (nugus, 11 deg) has a pitched sole at qpos0 (upstream stands on its
    # toes there and settles back flat): its box is fitted in the sole frame, pitched like the roll axis.
    roll_axis = d.xaxis[jid("left_ankle_roll")] * np.sign(d.xaxis[jid("left_ankle_roll")][0])
    tilt = float(np.arctan2(-roll_axis[2], roll_axis[0]))
    tilt = tilt if abs(tilt) > np.deg2rad(3) else 0.0
    c, s_ = np.cos(-tilt), np.sin(-tilt)
    level = {link: np.eye(3) for link in LINKS}
    level["foot"] = np.array([[c, 0, s_], [0, 1, 0], [-s_, 0, c]])
    links, points = {}, {}
    for link, (_, parent) in LINKS.items():
        bodies = [b for b, s in seg.items() if s == link]
        rbodies = [b for b, s in seg.items() if s == "R:" + link]
        pos = anchor[link] - anchor[parent] if parent else np.zeros(3)
        if not bodies:
            links[link] = Link(_r(pos), 0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
            points[link] = np.zeros((0, 3))
            continue
        mass, com, inertia = _mass_props(m, d, bodies)
        if rbodies:
            mass = 0.5 * (mass + _mass_props(m, d, rbodies)[0])
        links[link] = Link(_r(pos), _r(mass), _r(com - anchor[link]), _r(np.diag(inertia), 8))
        geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] in bodies]
        pts = np.concatenate([_geom_points(m, d, g) for g in geoms]) if geoms else np.zeros((0, 3))
        points[link] = anchor[link] + (pts - anchor[link]) @ level[link].T  # in the sole frame
    sole = sid("left_foot") - anchor["foot"]
    sole_w = anchor["foot"] + level["foot"] @ sole
    farm = points["forearm"]
    far = farm[np.argmax(np.linalg.norm(farm - anchor["forearm"], axis=1))]
    hand = far - anchor["forearm"]

    def box(pts, ref):
        lo, hi = pts.min(0), pts.max(0)
        return lo - ref, hi - ref

    # collision shapes from the geometry's bounding boxes
    def radius(pts):
        ext = pts.max(0) - pts.min(0)
        return 0.5 * min(ext[0], ext[1])

    hip_y = abs(anchor["thigh"][1] - origin[1])
    thigh_r = min(radius(points["thigh"]), 0.85 * hip_y, 0.05) if len(points["thigh"]) else 0.02
    shank_r = min(radius(points["shank"]), 0.85 * hip_y, 0.05) if len(points["shank"]) else thigh_r
    arm_pts = np.concatenate([points["shoulder"], points["upper_arm"]])
    ua_r = min(radius(arm_pts), 0.04)
    fa_r = min(radius(points["forearm"]), 0.04)
    # the hanging forearm must clear the leg capsules at qpos0
    unit = hand / np.linalg.norm(hand)
    fa = (anchor["forearm"], far - fa_r * unit)
    for a, b, r in ((anchor["thigh"], anchor["shank"], thigh_r), (anchor["shank"], anchor["ankle"], shank_r)):
        gap = _segment_distance(*fa, a, b) - r - 0.003
        fa_r = max(min(fa_r, gap), 0.006)
    # trunk box: clear the arms at qpos0
    lo, hi = box(points["trunk"], origin)
    arm_inner = min(anchor["upper_arm"][1], anchor["forearm"][1]) - origin[1] - max(ua_r, fa_r) - 0.004
    hi[1] = min(hi[1], arm_inner)
    lo[1] = max(lo[1], -arm_inner)
    lo[2] = max(lo[2], 0.0)  # ends at the hip-pitch height (legs are below)
    trunk_box = Box(_r(0.5 * (lo + hi)), _r(0.5 * (hi - lo)))
    flo, fhi = box(points["foot"], sole_w)
    fhi[2] = min(fhi[2], 0.5 * (anchor["foot"] - sole_w)[2] + 0.02)  # a slab below the ankle
    flo[1] = max(flo[1], -(sole_w[1] - origin[1]) + 0.004)  # feet clear each other
    foot_box = Box(_r(0.5 * (flo + fhi)), _r(0.5 * (fhi - flo)))
    hpts = np.concatenate([points["neck"], points["head"]])
    hlo, hhi = box(hpts, anchor["head"])
    head_box = Box(_r(0.5 * (hlo + hhi)), _r(0.5 * (hhi - hlo)))
    names = (
        "shoulder_pitch",
        "shoulder_roll",
        "elbow",
        "hip_yaw",
        "hip_roll",
        "hip_pitch",
        "knee",
        "ankle_pitch",
        "ankle_roll",
    )
    spec = mujoco.MjSpec.from_file(str(UHG / f"{robot}.xml"))
    classes = {j.name: j.classname.name for j in spec.joints if j.classname.name not in ("", "main")}
    dofs = {n: (_dof(m, d, f"left_{n}", n, classes, robot) if jid(f"left_{n}") >= 0 else None) for n in names}
    for n in ("head_yaw", "head_pitch"):
        dofs[n] = _dof(m, d, n, n, classes, robot) if jid(n) >= 0 else None
    return RobotParams(
        name=robot,
        **links,
        sole=_r(sole),
        hand=_r(hand),
        camera=_r(sid("camera") - anchor["head"]),
        trunk_site=_r(sid("trunk") - origin),
        imu_site=_r(sid("torso") - origin),
        trunk_box=trunk_box,
        foot_box=foot_box,
        sole_pitch=_r(tilt),
        head_box=head_box,
        thigh_radius=_r(thigh_r),
        shank_radius=_r(shank_r),
        upper_arm_radius=_r(ua_r),
        forearm_radius=_r(fa_r),
        dofs=Dofs(**dofs),
    )


def literal(obj, named: bool = True) -> str:
    """Python source of a params dataclass, fields at their default left out."""
    if named and isinstance(obj, Servo) and obj in SERVOS:
        return SERVOS[obj]
    if dataclasses.is_dataclass(obj):
        parts = []
        for f in dataclasses.fields(obj):
            v = getattr(obj, f.name)
            if f.default is not dataclasses.MISSING and v == f.default:
                continue
            parts.append(f"{f.name}={literal(v)}")
        return f"{type(obj).__name__}({', '.join(parts)})"
    return repr(obj)


def main() -> None:
    robots = {robot: extract(robot) for robot in ROBOTS}
    for servo, name in SERVOS.items():
        print(f"{name} = {literal(servo, named=False)}")
    print("\nBUILTIN_PARAMS: dict[str, RobotParams] = {")
    for robot, params in robots.items():
        print(f"    {robot!r}: {literal(params)},")
    print("}")


if __name__ == "__main__":
    main()
