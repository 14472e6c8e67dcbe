"""Official bez2 parts swapped into the built-in bez2: success of the released policy (docs/task-v1.md).

Runs the released policy (``uhg:crossq_live.onnx``, action scale 6.2832) deterministically on
GetUp-Bez2-v1 from the evaluation bank of built-in bez2 revision 1, for revision 1 with groups of
the installed official model's parts swapped in (its inertias, its mesh collision geoms, or those
meshes' bounding boxes), for revision 2 and for the official model itself (the bank's states mapped
onto its joint layout: same pose, joint signs as its axes give). Each variant also counts the
robot's self-contacts: the share of the episodes' steps (up to the step that ends each) with a
contact between two leg links (hip-yaw, hip-roll, thigh, shank, ankle, foot), and with one between
the hip-roll link and the knee (thigh or shank). Prints a markdown table; ``--json`` keeps it, with
the share of every pair of links.

    .venv/bin/python tools/bez2_swaps.py [--variants rev1,hip_roll,...] [--episodes 100] [--json OUT]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from getup_bench.agents.baselines import OnnxPolicy
from getup_bench.eval.evaluate import run_episodes
from getup_bench.robots import assets, builtin, load
from getup_bench.robots.builder import build_spec
from getup_bench.robots.params import BUILTIN_PARAMS
from getup_bench.robots.robot import Robot
from getup_bench.tasks.banks import Bank
from getup_bench.tasks.envs import make_core, task_banks
from getup_bench.tasks.registry import get_spec

TASK = "GetUp-Bez2-v1"
POLICY = "uhg:crossq_live.onnx"
ACTION_SCALE = 6.2832
SIDES = ("left", "right")
# official body -> built-in body (the frames coincide, except the root: see Official.offset)
BODY_MAP = {"torso_2023": "trunk", "neck": "neck", "head": "head"} | {
    f"{s}_{official}": f"{s}_{own}"
    for s in SIDES
    for official, own in (
        ("shoulder", "shoulder"),
        ("bicep", "upper_arm"),
        ("forearm", "forearm"),
        ("hip_side", "hip_yaw"),
        ("hip_front", "hip_roll"),
        ("thigh", "thigh"),
        ("calve", "shank"),
        ("ankle", "ankle"),
        ("foot", "foot"),
    )
}
LEG_LINKS = ("hip_yaw", "hip_roll", "thigh", "shank", "ankle", "foot")
KNEE_LINKS = ("thigh", "shank")


def _sided(*links: str) -> tuple[str, ...]:
    return tuple(f"{s}_{link}" for s in SIDES for link in links)


# mesh group -> (built-in geoms it replaces, official bodies whose mesh geoms it adds)
GROUPS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "feet": (_sided("foot"), _sided("foot")),
    "arms": (_sided("upper_arm", "forearm"), _sided("shoulder", "bicep", "forearm")),
    "hips": ((), _sided("hip_side", "hip_front")),
    "legs": (_sided("thigh", "shank"), _sided("thigh", "calve", "ankle")),
    "head": (("head",), ("neck", "head")),
    "hip_yaw": ((), _sided("hip_side")),
    "hip_roll": ((), _sided("hip_front")),
}
ALL_MESHES = ("feet", "arms", "hips", "legs", "head")


@dataclass
class Official:
    """The installed official bez2: the robot, its mesh collision geoms and where its root sits."""

    robot: Robot
    geoms: list[tuple[str, str, np.ndarray, np.ndarray]]  # (body, mesh, pos, quat), in file order
    mesh_files: dict[str, tuple[str, list[float]]]  # mesh -> (file, scale)
    offset: np.ndarray  # the official root body's origin in the built-in trunk frame

    @classmethod
    def load(cls, folder: Path) -> Official:
        spec = mujoco.MjSpec.from_file(str(folder / "scene_bez2.xml"))
        mesh_dir = Path(spec.modelfiledir) / spec.meshdir
        files = {m.name: (str(mesh_dir / m.file), list(m.scale)) for m in spec.meshes}
        geoms = [
            (g.parent.name, g.meshname, np.array(g.pos), np.array(g.quat))
            for g in spec.geoms
            if g.type == mujoco.mjtGeom.mjGEOM_MESH
        ]
        # as tasks on the official models run it: a placeholder box stands in for a missing torso mesh
        robot = load("uhg:bez2", assets_dir=folder, primitive_substitutes=True)
        offset = _trunk_site(builtin("bez2", 1).model) - _trunk_site(robot.model)
        return cls(robot, geoms, files, offset)

    def body_offset(self, body: str) -> np.ndarray:
        """Where the official body's origin sits in the frame of the built-in body it maps to."""
        return self.offset if BODY_MAP[body] == "trunk" else np.zeros(3)


def _trunk_site(m: mujoco.MjModel) -> np.ndarray:
    """The 'trunk' site in the root body's frame at qpos0."""
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "trunk")
    return d.xmat[1].reshape(3, 3).T @ (d.site_xpos[site] - d.xpos[1])


def _as_builtin(spec: mujoco.MjSpec) -> Robot:
    """Standardize and compile a modified revision-1 spec as the built-in bez2 is."""
    p = BUILTIN_PARAMS["bez2"]
    return Robot.from_spec(spec, name=p.name, source="builtin", metadata={"params": p})


def _replace(spec: mujoco.MjSpec, group: str) -> list[str]:
    """Delete the built-in geoms of ``group``; returns the official bodies whose geoms replace them."""
    remove, add = GROUPS[group]
    for g in list(spec.geoms):
        if g.name in remove:
            spec.delete(g)
    return list(add)


def with_meshes(official: Official, groups: tuple[str, ...]) -> Robot:
    """Revision 1 with the official mesh collision geoms of ``groups`` in place of its own."""
    spec = build_spec(BUILTIN_PARAMS["bez2"])
    added: set[str] = set()
    for group in groups:
        bodies = _replace(spec, group)
        for body, mesh, pos, quat in official.geoms:
            if body not in bodies:
                continue
            if mesh not in added:
                file, scale = official.mesh_files[mesh]
                spec.add_mesh(name=mesh, file=file, scale=scale)
                added.add(mesh)
            spec.body(BODY_MAP[body]).add_geom(
                name=f"m_{body}",
                type=mujoco.mjtGeom.mjGEOM_MESH,
                meshname=mesh,
                pos=list(pos + official.body_offset(body)),
                quat=list(quat),
                rgba=[0.6, 0.6, 0.6, 1],
            )
    return _as_builtin(spec)


def with_boxes(official: Official, groups: tuple[str, ...]) -> Robot:
    """Revision 1 with each official mesh geom of ``groups`` as its bounding box in its body's frame."""
    m = with_meshes(official, groups).model
    boxes = {}
    for g in range(m.ngeom):
        if m.geom_type[g] != mujoco.mjtGeom.mjGEOM_MESH:
            continue
        mesh = m.geom_dataid[g]
        start = m.mesh_vertadr[mesh]
        vert = m.mesh_vert[start : start + m.mesh_vertnum[mesh]]
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, m.geom_quat[g])
        body_frame = vert @ rot.reshape(3, 3).T + m.geom_pos[g]
        lo, hi = body_frame.min(0), body_frame.max(0)
        boxes[m.geom(g).name.removeprefix("m_")] = ((lo + hi) / 2, (hi - lo) / 2)
    spec = build_spec(BUILTIN_PARAMS["bez2"])
    for group in groups:
        for body in _replace(spec, group):
            center, half = boxes[body]
            spec.body(BODY_MAP[body]).add_geom(
                name=f"b_{body}", type=mujoco.mjtGeom.mjGEOM_BOX, size=list(half), pos=list(center)
            )
    return _as_builtin(spec)


def with_inertias(official: Official) -> Robot:
    """Revision 1 with the official bodies' mass, centre of mass and inertia, and its IMU body."""
    spec = build_spec(BUILTIN_PARAMS["bez2"])
    m = official.robot.model

    def set_inertial(body: mujoco.MjsBody, i: int, offset: np.ndarray) -> None:
        body.explicitinertial = True
        body.mass = float(m.body_mass[i])
        body.ipos = list(m.body_ipos[i] + offset)
        body.iquat = list(m.body_iquat[i])
        body.inertia = list(m.body_inertia[i])

    for name, own in BODY_MAP.items():
        set_inertial(spec.body(own), m.body(name).id, official.body_offset(name))
    imu = m.body("imu_link")
    parent = m.body(imu.parentid[0]).name
    pos = m.body_pos[imu.id] + official.body_offset(parent)
    set_inertial(spec.body(BODY_MAP[parent]).add_body(name="imu_link", pos=list(pos)), imu.id, np.zeros(3))
    return _as_builtin(spec)


def map_bank(bank: Bank, source: Robot, official: Official) -> Bank:
    """``bank``'s states (of ``source``) in the official model's qpos and ctrl layout: same pose."""
    ms, mo = source.model, official.robot.model
    ds, do = mujoco.MjData(ms), mujoco.MjData(mo)
    mujoco.mj_kinematics(ms, ds)
    mujoco.mj_kinematics(mo, do)
    sign = {}  # built-in joint -> (official qpos address, +-1 as their axes agree at qpos0)
    for j in range(1, ms.njnt):
        jo = mo.joint(ms.joint(j).name).id
        sign[j] = (mo.jnt_qposadr[jo], float(np.round(ds.xaxis[j] @ do.xaxis[jo])))
    qpos = np.zeros((len(bank), mo.nq))
    ctrl = np.zeros((len(bank), mo.nu))
    for i, (q, c) in enumerate(zip(bank.qpos, bank.ctrl, strict=True)):
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, q[3:7])
        qpos[i, :3] = q[:3] + rot.reshape(3, 3) @ official.offset
        qpos[i, 3:7] = q[3:7]
        for j, (adr, s) in sign.items():
            qpos[i, adr] = s * q[ms.jnt_qposadr[j]]
        for a in range(ms.nu):
            ao = mo.actuator(ms.actuator(a).name).id
            ctrl[i, ao] = sign[ms.actuator_trnid[a, 0]][1] * c[a]
    robot = official.robot
    return Bank(robot.name, robot.model_hash, bank.split, bank.seed, bank.generator, qpos, ctrl)


VARIANTS: dict[str, tuple[str, Callable[[Official], Robot]]] = {
    "rev1": ("revision 1", lambda o: builtin("bez2", 1)),
    "inertias": ("+ official inertias", with_inertias),
    "legs": ("+ official leg meshes (thigh, shank, ankle)", lambda o: with_meshes(o, ("legs",))),
    "head": ("+ official head mesh", lambda o: with_meshes(o, ("head",))),
    "feet": ("+ official foot meshes", lambda o: with_meshes(o, ("feet",))),
    "arms": ("+ official arm meshes", lambda o: with_meshes(o, ("arms",))),
    "hip_yaw": ("+ official hip-yaw bracket mesh", lambda o: with_meshes(o, ("hip_yaw",))),
    "hip_roll": ("+ official hip-roll bracket mesh alone", lambda o: with_meshes(o, ("hip_roll",))),
    "boxes": ("+ all official meshes, each as its bounding box", lambda o: with_boxes(o, ALL_MESHES)),
    "meshes": ("+ all official meshes", lambda o: with_meshes(o, ALL_MESHES)),
    "rev2": ("+ hip-yaw capsule (revision 2)", lambda o: builtin("bez2", 2)),
    "official": ("official model, the same states", lambda o: o.robot),
}


class ContactCounter:
    """Which pairs of links (built-in names, sides dropped) touch, counted once per episode step."""

    def __init__(self, robot: Robot):
        self.model = robot.model
        self.data = mujoco.MjData(self.model)
        names = [self.model.body(b).name for b in range(self.model.nbody)]
        own = [BODY_MAP.get(n, n) for n in names]
        self.link = [n.removeprefix("left_").removeprefix("right_") for n in own]
        self.pairs: Counter[tuple[str, str]] = Counter()
        self.leg = self.knee = self.steps = 0

    def count(self, core, live: np.ndarray) -> None:
        m, d = self.model, self.data
        for env in np.flatnonzero(live):
            d.qpos[:] = core.backend.get_qpos(int(env))
            mujoco.mj_kinematics(m, d)
            mujoco.mj_collision(m, d)
            seen = set()
            for c in d.contact[: d.ncon]:
                a, b = (self.link[m.geom_bodyid[g]] for g in c.geom)
                seen.add((min(a, b), max(a, b)))
            self.pairs.update(seen)
            self.leg += any(a in LEG_LINKS and b in LEG_LINKS for a, b in seen)
            self.knee += any("hip_roll" in (a, b) and (a in KNEE_LINKS or b in KNEE_LINKS) for a, b in seen)
            self.steps += 1

    def shares(self) -> dict:
        n = max(self.steps, 1)
        pairs = {f"{a}-{b}": v / n for (a, b), v in self.pairs.most_common() if "world" not in (a, b)}
        return {"leg_self_contact": self.leg / n, "knee_hip_roll": self.knee / n, "pairs": pairs}


def evaluate(policy, robot: Robot, bank: Bank, episodes: int) -> dict:
    """Success of ``policy`` from the first ``episodes`` states of ``bank``, and self-contact shares."""
    q, c = bank.qpos[:episodes], bank.ctrl[:episodes]
    bank = Bank(robot.name, robot.model_hash, bank.split, bank.seed, bank.generator, q, c)
    counter = ContactCounter(robot)
    _, core = make_core(TASK, episodes, split="eval", robots=[robot], banks=[bank], seed=0, progress=False)
    try:  # counts each episode's steps up to the one that ends it
        ep = run_episodes(core, policy, np.arange(episodes), on_step=lambda c, res, live: counter.count(c, live))
    finally:
        core.close()
    ok = ep["success"]
    return {
        "success": float(ok.mean()),
        "successes": int(ok.sum()),
        "episodes": episodes,
        "terminated": int(ep["terminated"].sum()),
    } | counter.shares()


def table(rows: dict[str, dict]) -> list[str]:
    lines = [
        "| variant | success | leg self-contact | knee on hip-roll link |",
        "|---|---:|---:|---:|",
    ]
    for r in rows.values():
        lines.append(
            f"| {r['label']} | {100 * r['success']:.0f} % | {100 * r['leg_self_contact']:.1f} % "
            f"| {100 * r['knee_hip_roll']:.1f} % |"
        )
    return lines


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--variants", default=",".join(VARIANTS), help=f"comma-separated: {','.join(VARIANTS)}")
    ap.add_argument("--episodes", type=int, default=100, help="use the bank's first N states (default 100)")
    ap.add_argument("--json", metavar="OUT", help="write the rows (and every link pair's share) here")
    args = ap.parse_args(argv)
    names = [n for n in args.variants.split(",") if n]
    unknown = [n for n in names if n not in VARIANTS]
    if unknown:
        ap.error(f"unknown variants {', '.join(unknown)}; valid: {', '.join(VARIANTS)}")
    folder = assets.uhg_dir()
    if "bez2" not in assets.installed_robots(folder):
        print(
            f"error: the official models are not installed in {folder}; run `getup-bench assets fetch uhg`",
            file=sys.stderr,
        )
        return 1
    official = Official.load(folder)
    for sub in official.robot.metadata.get("primitive_substitutes") or []:
        print(f"note: uhg:bez2: {sub['file']} is not installed; a placeholder box stands in", file=sys.stderr)
    rev1 = builtin("bez2", 1)
    bank = task_banks(get_spec(TASK), [rev1], "eval")[0]
    episodes = min(args.episodes, len(bank))
    policy = OnnxPolicy.load(POLICY, action_scale=ACTION_SCALE)
    rows = {}
    for name in names:
        label, make = VARIANTS[name]
        robot = make(official)
        states = map_bank(bank, rev1, official) if robot is official.robot else bank
        start = time.perf_counter()
        rows[name] = {
            "label": label,
            "model_hash": robot.model_hash,
            **evaluate(policy, robot, states, episodes),
        }
        took = time.perf_counter() - start
        print(f"{name}: {100 * rows[name]['success']:.0f} % ({took:.0f} s)", file=sys.stderr, flush=True)
    print("\n".join(table(rows)))
    if args.json:
        out = {"task": TASK, "policy": POLICY, "bank_hash": bank.hash, "episodes": episodes, "rows": rows}
        with open(args.json, "w") as f:
            json.dump(out, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
