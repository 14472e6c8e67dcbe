"""Built-in parametric robots: fidelity to the upstream figures, stability, mirror symmetry, sampler."""

from __future__ import annotations

import copy
import hashlib
import re

import mujoco
import numpy as np
import pytest

from getup_bench.robots import BUILTIN_ROBOTS, Robot, build_robot, builtin, load, revisions, sample_morphology
from getup_bench.robots.params import BUILTIN_PARAMS, BUILTIN_REVISIONS
from getup_bench.robots.robot import PITCH_DOFS, head_height_at

PRIMITIVES = {
    int(t) for t in (mujoco.mjtGeom.mjGEOM_BOX, mujoco.mjtGeom.mjGEOM_CAPSULE, mujoco.mjtGeom.mjGEOM_SPHERE)
}
SEGMENTS = {
    "thigh_hip_pitch_to_knee_m": ("left_hip_pitch", "left_knee"),
    "shank_knee_to_ankle_pitch_m": ("left_knee", "left_ankle_pitch"),
    "upper_arm_shoulder_pitch_to_elbow_m": ("left_shoulder_pitch", "left_elbow"),
}
N_SAMPLES = 20
# Every built-in model, revisions as name@revision.
MODELS = tuple(name if rev == 1 else f"{name}@{rev}" for name in BUILTIN_ROBOTS for rev in revisions(name))
# Pinned: a model hash names the banks and results of a model; a change here is a new revision.
MODEL_HASHES = {
    "bez1": "9175f350b4cca155",
    "op3_rot": "0afb528333ee8389",
    "bez2": "312cce795c623b8c",
    "bez2@2": "97b4b384889a1ff0",
    "bez3": "87f537429a96030e",
    "sigmaban": "8e0f0b0067735fdd",
    "wolfgang": "7d7e045ba4288d92",
    "nugus": "bea0971f56a2dfce",
}
# The first morphologies of GetUp-Procedural-* (sample_morphology from default_rng(0)), hashed
# with every number of their MJCF rounded to 4 significant digits: the raw model hashes of these
# MjSpec-built models changed between machines with the same MuJoCo version and builder (the
# built-in hashes above held), which last-digit differences in the compiled numbers explain.
PROCEDURAL_HASHES = ("25e985bc479f4512", "9724768eb4f34b1d", "0da1b3724f13043c", "435100a3bf7bdfa8")


def _rounded_xml_hash(xml: str) -> str:
    rounded = re.sub(r"-?\d+\.\d+(?:e[-+]?\d+)?", lambda m: f"{float(m.group()):.4g}", xml)
    return hashlib.sha256(rounded.encode()).hexdigest()[:16]


def _id(m: mujoco.MjModel, kind, name: str) -> int:
    i = mujoco.mj_name2id(m, kind, name)
    assert i >= 0, name
    return i


def _anchor(m, d, joint: str) -> np.ndarray:
    return d.xanchor[_id(m, mujoco.mjtObj.mjOBJ_JOINT, joint)]


def _site(m, d, site: str) -> np.ndarray:
    return d.site_xpos[_id(m, mujoco.mjtObj.mjOBJ_SITE, site)]


def _forearm_reach(m, d) -> float:
    """Elbow anchor to the farthest point of the left forearm's geoms."""
    elbow = _anchor(m, d, "left_elbow")
    body = _id(m, mujoco.mjtObj.mjOBJ_BODY, "left_forearm")
    reach = 0.0
    for g in np.flatnonzero(m.geom_bodyid == body):
        assert m.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE
        ends = d.geom_xpos[g] + np.outer([-1, 1], m.geom_size[g, 1] * d.geom_xmat[g].reshape(3, 3)[:, 2])
        reach = max(reach, np.linalg.norm(ends - elbow, axis=1).max() + m.geom_size[g, 0])
    return reach


def _tilt_deg(d: mujoco.MjData, robot: Robot) -> float:
    return float(np.degrees(np.arccos(np.clip(d.xmat[robot.trunk_body][8], -1.0, 1.0))))


def _warnings(d: mujoco.MjData) -> list[int]:
    return [i for i in range(len(d.warning)) if d.warning[i].number > 0]


def _self_contacts(m, d) -> list[tuple[str, str]]:
    c = d.contact[: d.ncon]
    pairs = zip(c.geom1, c.geom2, strict=True)
    return [(m.geom(a).name, m.geom(b).name) for a, b in pairs if 0 not in (a, b)]


def _check_stands(robot: Robot) -> None:
    """Passive 2 s stand from the nominal pose holding the reset targets."""
    m = robot.model
    d = mujoco.MjData(m)
    d.qpos[:] = robot.nominal_qpos
    d.ctrl[:] = robot.hold_ctrl()
    mujoco.mj_step(m, d, nstep=1000)
    assert _tilt_deg(d, robot) < 20.0
    assert head_height_at(m, d.qpos) > 0.8 * robot.nominal_head_height
    assert not _warnings(d)


def _check_settles(robot: Robot, seed: int, seconds: float = 3.0) -> None:
    """Dropped lying (trunk pitched 90 deg, 0.3 m up) with random targets, it comes to rest in time."""
    m = robot.model
    d = mujoco.MjData(m)
    d.qpos[:] = robot.nominal_qpos
    d.qpos[2] = 0.3
    d.qpos[3:7] = [np.cos(np.pi / 4), 0.0, np.sin(np.pi / 4), 0.0]
    mujoco.mj_forward(m, d)
    assert d.ncon == 0, "starts clear of the floor"
    lo, hi = m.actuator_ctrlrange.T
    limited = m.actuator_ctrllimited == 1
    rng = np.random.default_rng(seed)
    d.ctrl[:] = rng.uniform(np.where(limited, lo, -1.0), np.where(limited, hi, 1.0))
    peak = 0.0
    for _ in range(round(seconds / 0.25)):
        mujoco.mj_step(m, d, nstep=125)
        peak = max(peak, float(np.abs(d.qvel).max()))
    assert np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all()
    assert peak < 50.0, "no blow-up"
    assert not _warnings(d)
    assert robot.floor_geom in (c := d.contact[: d.ncon]).geom1 or robot.floor_geom in c.geom2, "on the floor"
    assert np.abs(d.qvel).max() < 0.5, "at rest"


# ------------------------------------------------------------------------------------------- API


def test_builtin_names_and_cache() -> None:
    assert BUILTIN_ROBOTS == ("bez1", "op3_rot", "bez2", "bez3", "sigmaban", "wolfgang", "nugus")
    assert set(BUILTIN_PARAMS) == set(BUILTIN_ROBOTS)
    assert builtin("wolfgang") is builtin("wolfgang")
    r = builtin("wolfgang")
    assert (r.name, r.source) == ("wolfgang", "builtin")
    with pytest.raises(ValueError, match=r"did you mean wolfgang.*valid: bez1, op3_rot"):
        builtin("wolfgan")
    with pytest.raises(ValueError, match="valid: bez1"):
        builtin("asimo")


def test_model_hashes_are_pinned() -> None:
    assert {name: load(name).model_hash for name in MODELS} == MODEL_HASHES
    rng = np.random.default_rng(0)
    robots = [build_robot(sample_morphology(rng)) for _ in PROCEDURAL_HASHES]
    assert tuple(_rounded_xml_hash(r.xml) for r in robots) == PROCEDURAL_HASHES
    again = build_robot(sample_morphology(np.random.default_rng(0)))
    assert again.model_hash == robots[0].model_hash  # deterministic on one machine


def test_revisions() -> None:
    assert revisions("bez2") == (1, 2) and revisions("wolfgang") == (1,)
    assert builtin("bez2", 1) is builtin("bez2") and load("bez2@2") is builtin("bez2", 2)
    old, new = builtin("bez2"), builtin("bez2", 2)
    assert (new.name, new.base_name, new.source, new.metadata["revision"]) == ("bez2", "bez2", "builtin", 2)
    assert new.model_hash != old.model_hash
    assert (
        BUILTIN_REVISIONS["bez2", 2].hip_yaw_capsule is not None
        and BUILTIN_PARAMS["bez2"].hip_yaw_capsule is None
    )
    # the same robot plus one capsule per hip-yaw link, mirror images of each other
    assert new.model.ngeom == old.model.ngeom + 2
    np.testing.assert_array_equal(new.model.body_mass, old.model.body_mass)
    m = new.model
    left, right = (_id(m, mujoco.mjtObj.mjOBJ_GEOM, f"{s}_hip_yaw") for s in ("left", "right"))
    assert (
        m.body(m.geom_bodyid[left]).name == "left_hip_yaw"
        and m.geom_type[left] == mujoco.mjtGeom.mjGEOM_CAPSULE
    )
    np.testing.assert_allclose(m.geom_pos[right], m.geom_pos[left] * [1, -1, 1])
    np.testing.assert_allclose(m.geom_size[right], m.geom_size[left])
    with pytest.raises(ValueError, match="has no revision 3; revisions: 1, 2"):
        builtin("bez2", 3)
    with pytest.raises(ValueError, match="has no revision 2; revisions: 1"):
        builtin("wolfgang", 2)


# -------------------------------------------------------------------------------------- fidelity


@pytest.mark.parametrize("name", BUILTIN_ROBOTS)
def test_fidelity(name: str, robot_figures: dict) -> None:
    fig = robot_figures[name]
    kin = fig["kinematics_qpos0"]
    robot = builtin(name)
    m = robot.model
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)

    assert robot.total_mass == pytest.approx(fig["total_mass_kg"], rel=0.02)
    assert robot.nominal_head_height == pytest.approx(kin["qpos0_head_height_env_formula_m"], rel=0.03)
    seg = kin["segments"]
    for key, (a, b) in SEGMENTS.items():
        assert np.linalg.norm(_anchor(m, d, a) - _anchor(m, d, b)) == pytest.approx(seg[key], rel=0.05), key
    assert _forearm_reach(m, d) == pytest.approx(seg["forearm_elbow_to_farthest_geom_point_m"], rel=0.05)
    mid = {
        j: 0.5 * (_anchor(m, d, f"left_{j}") + _anchor(m, d, f"right_{j}"))
        for j in ("hip_pitch", "shoulder_pitch")
    }
    torso = np.linalg.norm(mid["shoulder_pitch"] - mid["hip_pitch"])
    assert torso == pytest.approx(seg["torso_hip_pitch_mid_to_shoulder_pitch_mid_m"], rel=0.05)

    assert m.nu == fig["nu"]
    for dof, sides in fig["pitch_dofs"].items():
        up = sides["left"]
        a = _id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, f"left_{dof}")
        j = m.actuator_trnid[a, 0]
        v = m.jnt_dofadr[j]
        np.testing.assert_allclose(m.actuator_ctrlrange[a], up["ctrlrange_rad"], atol=1e-6, err_msg=dof)
        np.testing.assert_allclose(m.actuator_forcerange[a], up["forcerange_Nm"], atol=1e-6, err_msg=dof)
        assert m.actuator_gainprm[a, 0] == pytest.approx(up["kp"], abs=1e-6)
        np.testing.assert_allclose(m.actuator_biasprm[a, :3], [0.0, -up["kp"], -up["kv"]], atol=1e-6)
        assert bool(m.actuator_forcelimited[a]) == up["forcelimited"]
        assert m.dof_damping[v] == pytest.approx(up["damping"], abs=1e-6)
        assert m.dof_armature[v] == pytest.approx(up["armature"], abs=1e-6)
        assert m.dof_frictionloss[v] == pytest.approx(up["frictionloss"], abs=1e-6)
        np.testing.assert_allclose(d.xaxis[j], up["axis_world_at_qpos0"], atol=0.01)
        assert not m.jnt_limited[j] or up["joint_limited"]


@pytest.mark.parametrize("name", MODELS)
def test_model_structure(name: str) -> None:
    robot = load(name)
    m = robot.model
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    assert m.geom_type[0] == mujoco.mjtGeom.mjGEOM_PLANE and m.geom(0).name == "floor"
    np.testing.assert_allclose(m.geom_friction[0], [1.0, 0.005, 0.0001])
    robot_geoms = np.arange(1, m.ngeom)
    assert {int(t) for t in m.geom_type[robot_geoms]} <= PRIMITIVES and m.ngeom <= 16
    assert (m.geom_contype[robot_geoms] == 1).all() and (m.geom_conaffinity[robot_geoms] == 1).all()
    assert m.opt.timestep == 0.002 and m.opt.integrator == mujoco.mjtIntegrator.mjINT_EULER
    assert m.opt.cone == mujoco.mjtCone.mjCONE_PYRAMIDAL and m.opt.iterations == 100
    assert (m.actuator_biastype == mujoco.mjtBias.mjBIAS_AFFINE).all()
    np.testing.assert_allclose(m.actuator_biasprm[:, 1], -m.actuator_gainprm[:, 0])
    # standing at qpos0: trunk and its site world-aligned, soles on the floor, no self-contact
    np.testing.assert_allclose(
        d.site_xmat[_id(m, mujoco.mjtObj.mjOBJ_SITE, "trunk")], np.eye(3).ravel(), atol=1e-9
    )
    signs = np.array(np.meshgrid(*[[-1, 1]] * 3)).reshape(3, -1).T
    for side in ("left", "right"):
        g = _id(m, mujoco.mjtObj.mjOBJ_GEOM, f"{side}_foot")
        corners = d.geom_xpos[g] + (signs * m.geom_size[g]) @ d.geom_xmat[g].reshape(3, 3).T
        assert corners[:, 2].min() == pytest.approx(0.0, abs=1e-6), side
    assert _self_contacts(m, d) == []
    assert np.array_equal(robot.nominal_qpos, m.qpos0)
    # the standardized MJCF reproduces the model (MJCF numbers carry 6 significant digits)
    again = mujoco.MjModel.from_xml_string(robot.xml)
    assert (again.nq, again.nu, again.ngeom, again.nsensordata) == (m.nq, m.nu, m.ngeom, m.nsensordata)
    np.testing.assert_allclose(again.body_mass, m.body_mass, rtol=1e-5)
    np.testing.assert_allclose(again.qpos0, m.qpos0, rtol=1e-5, atol=1e-9)


@pytest.mark.parametrize("name", MODELS)
def test_passive_stand(name: str) -> None:
    _check_stands(load(name))


@pytest.mark.parametrize("name", MODELS)
def test_settles_from_lying(name: str) -> None:
    _check_settles(load(name), seed=MODELS.index(name))


@pytest.mark.parametrize("name", MODELS)
def test_mirror_symmetry(name: str) -> None:
    """The same ctrl on left and right pitch actuators gives a mirror-symmetric pose (in the air)."""
    robot = load(name)
    m = robot.model
    lo, hi = m.actuator_ctrlrange[robot.pitch_actuators[0]].T  # bez3: upstream range, not enforced
    np.testing.assert_array_equal(
        m.actuator_ctrlrange[robot.pitch_actuators[0]], m.actuator_ctrlrange[robot.pitch_actuators[1]]
    )
    d = mujoco.MjData(m)
    d.qpos[:] = robot.nominal_qpos
    d.qpos[2] = 3.0
    ctrl = robot.hold_ctrl()
    target = np.random.default_rng(1).uniform(lo, hi)
    ctrl[robot.pitch_actuators[0]] = target
    ctrl[robot.pitch_actuators[1]] = target
    d.ctrl[:] = ctrl
    m_free = copy.copy(m)
    m_free.opt.gravity[:] = 0.0
    mujoco.mj_step(m_free, d, nstep=1500)
    np.testing.assert_allclose(d.qpos[robot.pitch_qpos[0]], d.qpos[robot.pitch_qpos[1]], atol=1e-4)
    trunk_pos, trunk_rot = d.xpos[robot.trunk_body], d.xmat[robot.trunk_body].reshape(3, 3)
    for part in ("foot", "hand"):
        left, right = ((_site(m, d, f"{s}_{part}") - trunk_pos) @ trunk_rot for s in ("left", "right"))
        np.testing.assert_allclose(left, right * [1.0, -1.0, 1.0], atol=1e-3, err_msg=part)
    # and the pose really moved: the servos reached their targets
    np.testing.assert_allclose(d.qpos[robot.pitch_qpos[0]], target, atol=0.05)


def test_pitch_dof_order() -> None:
    r = builtin("bez1")
    names = [r.model.actuator(i).name for i in r.pitch_actuators[0]]
    assert names == [f"left_{d}" for d in PITCH_DOFS]


# --------------------------------------------------------------------------------------- sampler


@pytest.fixture(scope="module")
def samples() -> list[Robot]:
    rng = np.random.default_rng(2025)
    return [build_robot(sample_morphology(rng), source="sampled") for _ in range(N_SAMPLES)]


def test_sampler_deterministic_names(samples: list[Robot]) -> None:
    again = sample_morphology(np.random.default_rng(2025))
    assert again == samples[0].metadata["params"]
    names = [r.name for r in samples]
    assert all(re.fullmatch(r"sampled-[0-9a-f]{8}", n) for n in names)
    assert len(set(names)) == N_SAMPLES
    heights = [r.nominal_head_height for r in samples]
    masses = [r.total_mass for r in samples]
    assert min(heights) >= 0.4 and max(heights) <= 0.9
    assert min(masses) >= 2.0 and max(masses) <= 9.0
    assert np.ptp(heights) > 0.15 and np.ptp(masses) > 2.0, "samples spread over the range"
    assert {r.nu for r in samples} == {18, 20}, "both arm layouts (with and without shoulder_roll)"


@pytest.mark.parametrize("i", range(N_SAMPLES))
def test_sampled_stands_and_settles(samples: list[Robot], i: int) -> None:
    robot = samples[i]
    m = robot.model
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    assert _self_contacts(m, d) == []
    _check_stands(robot)
    _check_settles(robot, seed=i, seconds=5.0)  # random blends may balance on a limb a while before tipping


@pytest.mark.parametrize("name", ["bez3", "wolfgang"])
def test_targets_are_clipped_to_the_ctrlrange_even_where_mujoco_does_not_enforce_it(name: str) -> None:
    # bez3's servos are ctrllimited="false" yet carry ranges, which upstream clips to (uhg-spec §3, §13)
    robot = builtin(name)
    left = robot.pitch_actuators[0]
    np.testing.assert_array_equal(robot.pitch_ctrlrange, robot.model.actuator_ctrlrange[left])
    if name == "bez3":
        assert not robot.model.actuator_ctrllimited[left].any()
        knee = np.degrees(robot.pitch_ctrlrange[PITCH_DOFS.index("knee")])
        np.testing.assert_allclose(knee, [-19.48, 68.75], atol=0.01)
