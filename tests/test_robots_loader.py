"""Official (UHG) and user MJCF loading into the canonical robot contract."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from getup_bench.robots import assets, load
from getup_bench.robots.loader import (
    UHG_PLACEHOLDER_BOXES,
    UHG_ROBOTS,
    MissingAssetError,
    lying_qpos,
    robot_geoms,
)
from getup_bench.robots.robot import (
    PITCH_DOFS,
    REQUIRED_ACTUATORS,
    REQUIRED_SITES,
    SIDES,
    TIMESTEP,
    RobotModelError,
)


@pytest.fixture(scope="module")
def uhg(uhg_dir):
    """All 7 official robots loaded once from the reference mirror (bez2 with its torso placeholder)."""
    return {r: load(f"uhg:{r}", assets_dir=uhg_dir, primitive_substitutes=(r == "bez2")) for r in UHG_ROBOTS}


def _site_body(m: mujoco.MjModel, site: str) -> str:
    return mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, int(m.site_bodyid[m.site(site).id]))


def test_bez2_missing_torso_mesh_is_a_clear_error(uhg_dir):
    with pytest.raises(MissingAssetError) as info:
        load("uhg:bez2", assets_dir=uhg_dir)
    msg = str(info.value)
    assert "meshes/bez2/base_link.stl" in msg
    assert "getup-bench assets fetch uhg" in msg and "primitive_substitutes=True" in msg
    assert isinstance(info.value, FileNotFoundError) and isinstance(info.value, RobotModelError)


def test_bez2_primitive_substitute_is_the_placeholder_box(uhg):
    robot = uhg["bez2"]
    (sub,) = robot.metadata["primitive_substitutes"]
    lo, hi = UHG_PLACEHOLDER_BOXES[("bez2", "base_link")]
    assert (
        sub["mesh"] == "base_link"
        and sub["file"] == "meshes/bez2/base_link.stl"
        and sub["basis"] == "placeholder"
    )
    m = robot.model
    torso = m.body("torso_2023").id
    boxes = [
        g for g in robot_geoms(m) if m.geom_bodyid[g] == torso and m.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX
    ]
    assert len(boxes) == 1
    np.testing.assert_allclose(m.geom_size[boxes[0]], 0.5 * (np.array(hi) - lo), atol=1e-9)
    np.testing.assert_allclose(m.geom_pos[boxes[0]], 0.5 * (np.array(hi) + lo), atol=1e-9)
    assert "meshes/bez2/base_link.stl" not in robot.metadata["files"]


def test_missing_mesh_without_placeholder_gets_an_inertia_box(tmp_path):
    xml = """<mujoco><asset><mesh name="m" file="gone.stl"/></asset><worldbody>
      <body name="b" pos="0 0 1"><inertial pos="0.01 0 0" mass="2" diaginertia="0.02 0.05 0.05"/>
      <geom type="mesh" mesh="m"/></body></worldbody></mujoco>"""
    path = tmp_path / "r.xml"
    path.write_text(xml)
    spec = mujoco.MjSpec.from_file(str(path))
    from getup_bench.robots.loader import missing_mesh_files, substitute_missing_meshes

    (sub,) = substitute_missing_meshes(spec, missing_mesh_files(spec), {})
    assert sub.basis == "inertia"
    m = spec.compile()
    g = 0
    assert m.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX
    a, b, c = m.geom_size[g]
    # A uniform 2 kg box with these half sizes has the body's inertia.
    np.testing.assert_allclose(
        2 / 3 * np.array([b * b + c * c, a * a + c * c, a * a + b * b]), [0.02, 0.05, 0.05]
    )
    np.testing.assert_allclose(m.geom_pos[g], [0.01, 0, 0], atol=1e-12)


@pytest.mark.parametrize("name", UHG_ROBOTS)
def test_contract_fields_bound(uhg, name):
    robot = uhg[name]
    m = robot.model
    assert robot.name == f"uhg:{name}" and robot.source == "uhg"
    assert m.opt.timestep == TIMESTEP and m.opt.noslip_iterations == 0
    for s, side in enumerate(SIDES):
        for k, dof in enumerate(PITCH_DOFS):
            aid = robot.pitch_actuators[s, k]
            assert m.actuator(aid).name == f"{side}_{dof}"
            assert (
                mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, int(m.actuator_trnid[aid, 0]))
                == f"{side}_{dof}"
            )
    names = {m.site(i).name for i in range(m.nsite)}
    assert set(REQUIRED_SITES) <= names and not {"torso", "camera"} & names
    assert _site_body(m, "imu") == "torso_2023" and _site_body(m, "trunk") == "torso_2023"
    imu = m.site("imu").id
    for sensor in ("gyro", "accelerometer"):  # references follow the renamed site
        assert m.sensor_objtype[m.sensor(sensor).id] == mujoco.mjtObj.mjOBJ_SITE
        assert m.sensor_objid[m.sensor(sensor).id] == imu
    assert set(REQUIRED_ACTUATORS) <= {m.actuator(i).name for i in range(m.nu)}


@pytest.mark.parametrize("name", UHG_ROBOTS)
def test_mass_and_head_height_match_reference_figures(uhg, robot_figures, name):
    robot, fig = uhg[name], robot_figures[name]
    assert robot.total_mass == pytest.approx(fig["total_mass_kg"], rel=1e-3)
    assert robot.nu == fig["nu"] and robot.nq == fig["nq"]
    assert _site_body(robot.model, "head") == fig["sites"]["camera"]
    assert robot.nominal_head_height == pytest.approx(
        fig["kinematics_qpos0"]["qpos0_head_height_env_formula_m"], abs=1e-3
    )


@pytest.mark.parametrize("name", UHG_ROBOTS)
def test_nominal_pose_stands_on_the_floor(uhg, name):
    robot = uhg[name]
    m, d = robot.model, mujoco.MjData(robot.model)
    d.qpos[:] = robot.nominal_qpos
    mujoco.mj_kinematics(m, d)
    assert np.allclose(robot.nominal_qpos[7:], 0.0)  # upstream stands at qpos0
    from getup_bench.robots.loader import _geom_lowest_z

    low = min(_geom_lowest_z(m, d, g) for g in robot_geoms(m, colliding=True))
    assert abs(low) < 1e-9
    for foot in ("left_foot", "right_foot"):
        assert -0.005 < d.site(foot).xpos[2] < 0.06  # foot sites sit at (bez1: 1 mm into) the sole


@pytest.mark.parametrize("name", UHG_ROBOTS)
def test_same_ctrl_on_both_sides_is_mirror_symmetric(uhg, name):
    """The task sends the left pitch targets to both sides: the pose must mirror about the sagittal plane."""
    robot = uhg[name]
    m, d = robot.model, mujoco.MjData(robot.model)
    mirror = np.diag([1.0, -1.0, 1.0])

    def pose(q):
        d.qpos[:] = robot.nominal_qpos
        for s in range(2):
            d.qpos[robot.pitch_qpos[s]] = q
        mujoco.mj_kinematics(m, d)
        rt, pt = d.xmat[robot.trunk_body].reshape(3, 3), d.xpos[robot.trunk_body]
        feet = [rt.T @ (d.site(f"{s}_foot").xpos - pt) for s in SIDES]
        # Orientation of the body each pitch joint moves (elbow, ..., ankle), in the trunk frame.
        bodies = m.jnt_bodyid[m.actuator_trnid[robot.pitch_actuators, 0]]
        rots = [[rt.T @ d.xmat[b].reshape(3, 3) for b in bodies[s]] for s in range(2)]
        return feet, rots

    q = np.array([-1.0, 0.8, -0.9, 1.2, -0.5])  # elbow, shoulder_pitch, hip_pitch, knee, ankle_pitch
    feet0, rots0 = pose(np.zeros(5))
    feet1, rots1 = pose(q)
    moved_l, moved_r = feet1[0] - feet0[0], feet1[1] - feet0[1]
    assert np.linalg.norm(moved_l) > 0.02  # the pose does move the feet
    np.testing.assert_allclose(mirror @ moved_l, moved_r, atol=1e-3)
    for k in range(5):
        turn_l = rots1[0][k] @ rots0[0][k].T
        turn_r = rots1[1][k] @ rots0[1][k].T
        np.testing.assert_allclose(mirror @ turn_l @ mirror, turn_r, atol=2e-3, err_msg=PITCH_DOFS[k])


def test_metadata_records_upstream_and_file_hashes(uhg):
    robot = uhg["wolfgang"]
    meta = robot.metadata
    assert meta["upstream"]["commit"] == assets.UHG_COMMIT
    manifest = assets.load_manifest()["files"]
    assert set(meta["files"]) == {"scene_wolfgang.xml", "wolfgang.xml"}
    for rel, sha in meta["files"].items():
        assert manifest[rel]["sha256"] == sha
    assert meta["matches_manifest"] is True
    assert meta["name_map"] == {"torso": "imu", "camera": "head"}
    assert len(uhg["nugus"].metadata["files"]) > 20  # meshes are hashed too


def test_lying_pose_is_on_the_floor_and_pitched(uhg):
    robot = uhg["sigmaban"]
    q = lying_qpos(robot.model, robot.nominal_qpos)
    d = mujoco.MjData(robot.model)
    d.qpos[:] = q
    mujoco.mj_kinematics(robot.model, d)
    up = d.xmat[robot.trunk_body].reshape(3, 3)[:, 0]  # the trunk's forward axis points up: on its back
    assert up[2] == pytest.approx(1.0, abs=1e-9)
    assert d.xpos[robot.trunk_body][2] < 0.2


USER_XML = """<mujoco model="toy">
  <worldbody>
    <geom name="ground" type="plane" size="2 2 0.1"/>
    <body name="base" pos="0 0 0.5"><freejoint/><geom type="box" size="0.1 0.1 0.1"/>
      <site name="base_site"/>
      <body name="leg" pos="0 0.05 -0.2"><joint name="lk" axis="0 1 0"/><geom type="capsule" size="0.02 0.1"/>
        <site name="lf"/></body>
    </body>
  </worldbody>
  <actuator><position name="l_knee" joint="lk" kp="10"/></actuator>
  <sensor><gyro name="g" site="base_site"/></sensor>
</mujoco>"""


def test_user_mjcf_reports_every_missing_name_in_one_error(tmp_path):
    path = tmp_path / "toy.xml"
    path.write_text(USER_XML)
    with pytest.raises(RobotModelError) as info:
        load(path)
    msg = str(info.value)
    for name in [*REQUIRED_ACTUATORS, *REQUIRED_SITES, "accelerometer", "floor"]:
        assert name in msg.split("The model has")[0], name
    assert "name_map" in msg and "l_knee" in msg  # hint plus what the model does have
    # Mapping some names shrinks the list to the rest.
    with pytest.raises(RobotModelError) as info:
        load(path, name_map={"l_knee": "left_knee", "base_site": "imu", "g": "gyro", "ground": "floor"})
    problems = str(info.value).split("The model has")[0]
    assert "left_knee" not in problems and "gyro" not in problems and "floor" not in problems
    assert "right_knee" in problems and "head" in problems and "accelerometer" in problems


def test_user_mjcf_with_name_map_loads(tmp_path, uhg_dir):
    """An upstream model re-labelled with user names loads once the names are mapped back."""
    spec = mujoco.MjSpec.from_file(str(uhg_dir / "scene_wolfgang.xml"))
    user_names = {"left_knee": "LKnee", "right_hip_pitch": "RHipPitch", "torso": "imu_link", "camera": "eyes"}
    for item in [*spec.actuators, *spec.sites]:
        if item.name in user_names:
            item.name = user_names[item.name]
    for s in spec.sensors:
        s.objname = user_names.get(s.objname, s.objname)
    path = tmp_path / "my_wolfgang.xml"
    path.write_text(spec.to_xml())
    with pytest.raises(RobotModelError, match="left_knee"):
        load(path)
    robot = load(
        path,
        name_map={"LKnee": "left_knee", "RHipPitch": "right_hip_pitch", "imu_link": "imu", "eyes": "head"},
    )
    assert robot.source == "user" and robot.name == "my_wolfgang"
    assert robot.total_mass == pytest.approx(6.1166, rel=1e-3)
    assert robot.metadata["files"]["my_wolfgang.xml"]


def test_unknown_names_and_files(tmp_path):
    with pytest.raises(RobotModelError, match="unknown official robot"):
        load("uhg:atlas", assets_dir=tmp_path)
    with pytest.raises(MissingAssetError, match="assets fetch uhg"):
        load("uhg:wolfgang", assets_dir=tmp_path)
    with pytest.raises(MissingAssetError, match="not a file"):
        load("no_such_robot")
    with pytest.raises(MissingAssetError):
        load(tmp_path / "missing.xml")


def test_builtin_names_dispatch_to_the_builtin_library():
    from getup_bench.robots import builtin

    assert load("bez1") is builtin("bez1")
    with pytest.raises(ValueError, match="do not apply"):
        load("bez1", primitive_substitutes=True)


def test_uhg_tasks_stand_in_for_bez2s_missing_torso_mesh(uhg_dir):
    """Tasks on the official models open bez2 with its placeholder torso (and say so)."""
    from getup_bench.robots.assets import fetch_uhg
    from getup_bench.tasks import get_spec
    from getup_bench.tasks.envs import task_robots

    fetch_uhg(from_path=uhg_dir)  # into the tests' own cache
    with pytest.warns(UserWarning, match="base_link.stl is not installed; a placeholder box stands in"):
        (robot,) = task_robots(get_spec("GetUp-Bez2-v1", assets="uhg"), "eval")
    assert robot.base_name == "bez2" and robot.metadata["primitive_substitutes"]
    (other,) = task_robots(get_spec("GetUp-Wolfgang-v1", assets="uhg"), "eval")
    assert other.name == "uhg:wolfgang" and other.base_name == "wolfgang"
