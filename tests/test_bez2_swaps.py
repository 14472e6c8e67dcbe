"""tools/bez2_swaps.py: each variant is a valid bez2 whose collision geoms differ from revision 1's as
named, and the bank mapping puts the official model in the same pose."""

from __future__ import annotations

from collections import Counter

import mujoco
import numpy as np
import pytest

from getup_bench.tasks.banks import Bank

BOX, CAPSULE, MESH = mujoco.mjtGeom.mjGEOM_BOX, mujoco.mjtGeom.mjGEOM_CAPSULE, mujoco.mjtGeom.mjGEOM_MESH


@pytest.fixture(scope="module")
def swaps(load_script):
    return load_script("tools/bez2_swaps.py")


@pytest.fixture(scope="module")
def official(swaps, uhg_dir):
    if not (uhg_dir / "scene_bez2.xml").is_file():
        pytest.skip(f"the official bez2 model is not in {uhg_dir}")
    return swaps.Official.load(uhg_dir)


def _geoms(robot) -> dict[str, tuple[str, int]]:
    """name -> (body, type) of every geom."""
    m = robot.model
    return {m.geom(g).name: (m.body(m.geom_bodyid[g]).name, int(m.geom_type[g])) for g in range(m.ngeom)}


def _sided(kind, *links) -> Counter:
    return Counter((f"{s}_{link}", int(kind)) for s in ("left", "right") for link in links)


def _diff(base: dict, geoms: dict) -> tuple[set[str], Counter]:
    """(names of the geoms of ``base`` gone, (body, type) of the geoms added)."""
    return set(base) - set(geoms), Counter(v for k, v in geoms.items() if k not in base)


def test_variants_swap_the_named_geoms(swaps, official):
    rev1 = swaps.builtin("bez2", 1)
    legs = _sided(MESH, "thigh", "shank", "ankle")
    head = Counter({("neck", int(MESH)): 1, ("head", int(MESH)): 1})
    feet = _sided(MESH, "foot")
    arms = _sided(MESH, "shoulder", "upper_arm", "forearm")
    hips = _sided(MESH, "hip_yaw", "hip_roll")
    meshes = legs + head + feet + arms + hips
    sided = lambda *links: {f"{s}_{link}" for s in ("left", "right") for link in links}  # noqa: E731
    removed_all = sided("thigh", "shank", "foot", "upper_arm", "forearm") | {"head"}
    expected = {  # (names of revision 1's geoms removed, (body, type) of the geoms added)
        "rev1": (set(), Counter()),
        "inertias": (set(), Counter()),
        "legs": (sided("thigh", "shank"), legs),
        "head": ({"head"}, head),
        "feet": (sided("foot"), feet),
        "arms": (sided("upper_arm", "forearm"), arms),
        "hip_yaw": (set(), _sided(MESH, "hip_yaw")),
        "hip_roll": (set(), _sided(MESH, "hip_roll")),
        "boxes": (removed_all, Counter({(body, int(BOX)): n for (body, _), n in meshes.items()})),
        "meshes": (removed_all, meshes),
        "rev2": (set(), _sided(CAPSULE, "hip_yaw")),
    }
    assert set(expected) | {"official"} == set(swaps.VARIANTS)
    base = _geoms(rev1)
    for name, (removed, added) in expected.items():
        robot = swaps.VARIANTS[name][1](official)
        assert (robot.nq, robot.nu) == (rev1.nq, rev1.nu), name
        assert _diff(base, _geoms(robot)) == (removed, added), name
    # every official mesh collision geom but the torso's is in "meshes"
    assert sum(meshes.values()) == len([g for g in official.geoms if g[0] != "torso_2023"]) == 20
    om = official.robot.model
    # the inertias variant carries the official model's mass, body by body
    m = swaps.VARIANTS["inertias"][1](official).model
    for body, own in swaps.BODY_MAP.items():
        assert m.body(own).mass[0] == pytest.approx(om.body(body).mass[0]), body
    assert m.body_subtreemass[0] == pytest.approx(om.body_subtreemass[0])


def test_bank_states_map_to_the_same_pose(swaps, official):
    rev1 = swaps.builtin("bez2", 1)
    rng = np.random.default_rng(0)
    qpos = np.tile(rev1.nominal_qpos, (4, 1))
    qpos[:, 7:] += rng.uniform(-0.5, 0.5, (4, rev1.nq - 7))
    qpos[:, 3:7] = rng.normal(size=(4, 4))
    qpos[:, 3:7] /= np.linalg.norm(qpos[:, 3:7], axis=1, keepdims=True)
    bank = Bank(rev1.name, rev1.model_hash, "eval", 0, "test", qpos, np.zeros((4, rev1.nu)))
    mapped = swaps.map_bank(bank, rev1, official)
    mb, mo = rev1.model, official.robot.model
    db, do = mujoco.MjData(mb), mujoco.MjData(mo)
    for q, qo in zip(bank.qpos, mapped.qpos, strict=True):
        db.qpos[:], do.qpos[:] = q, qo
        mujoco.mj_kinematics(mb, db)
        mujoco.mj_kinematics(mo, do)
        for site in ("trunk", "imu", "head", "left_foot", "right_foot"):
            gap = np.linalg.norm(db.site_xpos[mb.site(site).id] - do.site_xpos[mo.site(site).id])
            assert gap < 1e-3, site
