"""The batched CPU environment: task semantics, banks, resets, randomization, robustness."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from getup_bench import robots as robot_lib
from getup_bench.eval.evaluate import breakdown, evaluate_policy, outcomes
from getup_bench.robots.robot import PITCH_DOFS
from getup_bench.tasks import semantics as sem
from getup_bench.tasks.banks import POSTURES, bank_summary, generate_bank, load_or_build
from getup_bench.tasks.envs import GetUpEnv, GetUpVectorEnv, make_core, task_banks
from getup_bench.tasks.registry import get_spec

TINY = {"train_bank_size": 32}


def test_single_env_passes_gymnasium_and_sb3_checkers():
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = GetUpEnv("GetUp-Sigmaban-v0", **TINY)
    check_env(env, skip_render_check=True)
    sb3_check_env(env, warn=False)
    env.close()


def _rollout(env, seed, steps=12):
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for _ in range(steps):
        out.append(env.step(rng.uniform(-6, 6, size=env.action_space.shape))[0])
    return np.stack(out)


def test_seeded_resets_are_reproducible_bit_for_bit():
    a = GetUpEnv("GetUp-LOO-Wolfgang-v0", **TINY)
    b = GetUpEnv("GetUp-LOO-Wolfgang-v0", **TINY)
    assert np.array_equal(_rollout(a, 7), _rollout(b, 7))
    assert not np.array_equal(_rollout(a, 7), _rollout(a, 8))
    va = GetUpVectorEnv("GetUp-LOO-Wolfgang-v0", num_envs=4, **TINY)
    vb = GetUpVectorEnv("GetUp-LOO-Wolfgang-v0", num_envs=4, **TINY)
    assert np.array_equal(_rollout(va, 3), _rollout(vb, 3))


def test_observation_layout_follows_the_definition():
    env = GetUpEnv("GetUp-Wolfgang-v0", randomize=False, **TINY)
    obs0, info = env.reset(seed=0)
    assert info["robot"] == "wolfgang"
    assert np.all(obs0[5:10] == 0) and np.all(obs0[22:27] == 0)  # no q̇ history, no previous action
    robot = env.core.robots[0]
    ctrl0 = obs0[10:15].astype(np.float64)
    action = np.array([1.0, -2.0, 3.0, -4.0, 100.0])  # the last one is clipped to 2π
    obs, _, _, _, info = env.step(action)
    assert info["robot"] == "wolfgang"
    np.testing.assert_allclose(obs[22:27], np.clip(action, -2 * np.pi, 2 * np.pi), rtol=1e-6)
    lo, hi = robot.pitch_ctrlrange.T
    step = 0.05 * 2 * np.pi * env.core.time_ratio[0]
    expected = np.clip(
        np.clip(ctrl0 + 0.05 * np.clip(action, -2 * np.pi, 2 * np.pi), ctrl0 - step, ctrl0 + step), lo, hi
    )
    np.testing.assert_allclose(obs[10:15], expected, atol=1e-6)
    np.testing.assert_allclose(env.core.ctrl[0], expected, atol=1e-12)
    # q in the observation is the left pitch joints, in PITCH_DOFS order, as the benchmark sensors read them.
    block = env.core.backend.read()
    np.testing.assert_allclose(obs[0:5], sem.Readings.parse(block).q[0], atol=1e-6)
    assert len(PITCH_DOFS) == 5


def test_nan_action_is_a_clear_error():
    env = GetUpVectorEnv("GetUp-Bez1-v0", num_envs=3, **TINY)
    env.reset(seed=0)
    bad = np.zeros((3, 5))
    bad[1, 2] = np.nan
    with pytest.raises(ValueError, match=r"NaN or infinite for envs \[1\]"):
        env.step(bad)


def test_nan_action_lagged_check_holds_targets_and_raises_one_step_late():
    """What CUDA does (no host wait per step), exercised on the CPU backend."""
    env = GetUpVectorEnv("GetUp-Bez1-v0", num_envs=3, **TINY)
    env.reset(seed=0)
    core = env.core
    core.lag_action_check = True
    ctrl = core.ctrl.copy()
    bad = np.full((3, 5), 1.0)
    bad[2, 0] = np.inf
    env.step(bad)  # queued, not raised
    np.testing.assert_array_equal(core.ctrl[2], ctrl[2])  # env 2 held its targets
    assert not np.array_equal(core.ctrl[0], ctrl[0])
    with pytest.raises(ValueError, match=r"envs \[2\] in step 1 \(detected in step 2; those envs held"):
        env.step(np.zeros((3, 5)))
    env.step(bad)
    with pytest.raises(ValueError, match=r"envs \[2\] in step 3 \(detected in check_actions\(\)"):
        env.close()
    core.check_actions()  # nothing left pending


def test_blow_up_ends_that_episode_and_resets_it_without_crashing_the_batch():
    env = GetUpVectorEnv("GetUp-Wolfgang-v0", num_envs=4, randomize=False, **TINY)
    env.reset(seed=0)
    be = env.core.backend
    nq = be.robots[0].model.nq
    be._state[0][2, 1 + nq : 1 + nq + 6] = 1e12  # absurd root velocity in env 2
    obs, rew, term, trunc, info = env.step(np.zeros((4, 5)))
    assert term[2] and info["unstable"][2] and not info["is_success"][2]
    assert not info["unstable"][[0, 1, 3]].any()
    assert np.isfinite(obs).all() and np.isfinite(rew).all()
    obs, rew, *_ = env.step(np.zeros((4, 5)))  # the reset env steps normally again
    assert np.isfinite(obs).all()


def _standing_states(robot, n):
    qpos = np.tile(robot.nominal_qpos, (n, 1))
    ctrl = np.tile(robot.hold_ctrl(), (n, 1))
    return list(qpos), list(ctrl)


@pytest.mark.parametrize("name", robot_lib.BUILTIN_ROBOTS)
def test_holding_the_nominal_pose_from_standing_succeeds(name):
    robot = robot_lib.builtin(name)
    bank = generate_bank(robot, 4, seed=5)
    _, core = make_core(_specialist(name), 4, split="eval", robots=[robot], banks=[bank])
    qpos, ctrl = _standing_states(robot, 4)
    core.reset(np.arange(4), robots=np.zeros(4, dtype=int), qpos=qpos, ctrl=ctrl)
    for t in range(sem.V0.max_steps):
        res = core.step(np.zeros((4, 5)))
        assert not res.terminated.any(), f"{name} terminated at step {t}"
    assert res.truncated.all() and res.success.all()
    np.testing.assert_allclose(res.time_to_stand, 0.05)


def _specialist(name: str) -> str:
    from getup_bench.tasks import ROBOT_TOKENS

    return f"GetUp-{ROBOT_TOKENS[name]}-v0"


def test_zero_action_scores_about_zero_on_the_evaluation_bank():
    results = evaluate_policy(lambda obs: np.zeros((obs.shape[0], 5)), "GetUp-Wolfgang-v0", by_posture=True)
    r = results["wolfgang"]
    assert r["episodes"] == 100 and r["success_rate"] <= 0.03
    assert len(r["bank_hash"]) == 16
    # the breakdown covers every state once, postured as the bank summary counts them
    b = r["breakdown"]
    wolfgang = robot_lib.builtin("wolfgang")
    summary = bank_summary(wolfgang, task_banks(get_spec("GetUp-Wolfgang-v0"), [wolfgang], "eval")[0])
    for posture in POSTURES:
        assert sum(b[posture].values()) == round(100 * summary[posture])
    assert sum(b[p]["stood"] for p in POSTURES) == r["successes"]
    assert sum(b[p]["low"] for p in POSTURES) >= 90  # a zero action leaves the robot lying


def test_episode_outcomes_class_how_each_episode_ended():
    ep = {
        "success": np.array([True, False, False, False, False]),
        "terminated": np.array([False, False, False, True, False]),
        "final_relative_height": np.array([0.95, 0.62, 0.1, 0.7, 1.3]),
    }
    assert outcomes(ep, sem.V2).tolist() == ["stood", "half_up", "low", "terminated", "other"]
    wide = dataclasses.replace(sem.V2, success_band=0.3)  # the band reaches down to 0.7 H
    assert outcomes(ep, wide).tolist() == ["stood", "half_up", "low", "terminated", "other"]
    ep["final_relative_height"][1] = 0.75
    assert outcomes(ep, sem.V2)[1] == "half_up" and outcomes(ep, wide)[1] == "other"
    start = np.array(["prone", "supine", "supine", "prone", "side_or_other"])
    b = breakdown(start, outcomes(ep, sem.V2))
    assert b["prone"] == {"stood": 1, "half_up": 0, "low": 0, "terminated": 1, "other": 0}
    assert b["supine"]["half_up"] == b["supine"]["low"] == 1


def test_core_reports_the_true_relative_head_height_that_success_uses():
    spec, core = make_core("GetUp-Sigmaban-v2", 8, split="eval", seed=0, progress=False)
    core.reset(np.arange(8), robots=np.zeros(8, dtype=np.int64), bank_index=np.arange(8))
    for _ in range(3):
        res = core.step(np.zeros((8, 5)))
    band = np.abs(core.relative_head_height - 1.0) < sem.V2.success_band
    assert np.array_equal(band & ~res.terminated, res.success)
    assert np.all(np.abs(core.pitch) < np.pi)


def test_each_slot_knows_its_start_posture_as_the_evaluation_classes_it():
    from getup_bench.tasks.banks import postures, start_poses

    spec, core = make_core("GetUp-Sigmaban-v2", 100, split="eval", seed=0, progress=False)
    core.reset(np.arange(100), robots=np.zeros(100, dtype=np.int64), bank_index=np.arange(100))
    want = postures(start_poses(core.robots[0], core.banks[0])[0])
    got = np.asarray(POSTURES)[core.start_posture]
    assert {"prone", "supine"} <= set(want) and (got == want).mean() >= 0.98  # one physics step apart
    env = GetUpVectorEnv("GetUp-Sigmaban-v2", num_envs=4, split="eval", seed=0)
    env.reset(seed=0)
    first = np.asarray(POSTURES)[env.core.start_posture].copy()
    for _ in range(sem.V2.max_steps):
        _, _, term, trunc, info = env.step(np.zeros((4, 5)))
        if (done := term | trunc).any():
            break
    assert info["start_posture"][done].tolist() == first[done].tolist()
    assert set(info["start_posture"][~done]) <= {""}
    env.close()


def test_banks_rebuild_bit_identically_and_splits_are_disjoint():
    robot = robot_lib.builtin("bez1")
    a, b = generate_bank(robot, 24, seed=11), generate_bank(robot, 24, seed=11)
    assert a.hash == b.hash and np.array_equal(a.qpos, b.qpos)
    other = generate_bank(robot, 24, seed=12)
    assert other.hash != a.hash
    assert not (a.qpos[:, None, :] == other.qpos[None, :, :]).all(axis=-1).any()
    cached = load_or_build(robot, "eval", 11, 24)
    assert cached.hash == a.hash
    from getup_bench.tasks import banks

    assert f"-g{banks.generator_fingerprint()}-" in banks.bank_path(robot, "eval", 11, 24).name
    again = load_or_build(robot, "eval", 11, 24)  # read back from the cache
    assert again.hash == a.hash


def test_bank_cache_key_covers_what_the_generator_reads_from_the_robot():
    import copy

    from getup_bench.tasks.banks import bank_path

    robot = robot_lib.builtin("bez3")
    changed = copy.copy(robot)
    changed.pitch_ctrlrange = robot.pitch_ctrlrange * 0.5  # same compiled model, other target ranges
    assert changed.model_hash == robot.model_hash
    assert bank_path(changed, "eval", 0, 100) != bank_path(robot, "eval", 0, 100)


def test_bank_states_are_fallen_not_standing():
    robot = robot_lib.builtin("sigmaban")
    bank = generate_bank(robot, 48, seed=3)
    _, core = make_core(_specialist("sigmaban"), 48, split="eval", robots=[robot], banks=[bank])
    core.reset(np.arange(48), robots=np.zeros(48, dtype=int), bank_index=np.arange(48))
    now = sem.Readings.parse(core.backend.read())
    assert not sem.in_stand_band(sem.head_height(now.head_z, now.feet_z), robot.nominal_head_height).any()
    assert (np.abs(sem.trunk_pitch(now.trunk_quat)) <= sem.V0.terminate_pitch).all()


def test_training_banks_follow_upstream_and_keep_near_standing_starts():
    robot = robot_lib.builtin("sigmaban")
    bank = generate_bank(robot, 96, seed=3, split="train", generator="fall-train-v1")
    assert bank.generator == "fall-train-v1"
    _, core = make_core(_specialist("sigmaban"), 96, robots=[robot], banks=[bank], randomize=False)
    core.reset(np.arange(96), robots=np.zeros(96, dtype=int), bank_index=np.arange(96))
    now = sem.Readings.parse(core.backend.read())
    standing = sem.in_stand_band(sem.head_height(now.head_z, now.feet_z), robot.nominal_head_height)
    assert 0.02 <= standing.mean() <= 0.25  # upstream: reset_final_p = 0.1 plus lucky drops
    assert (np.abs(sem.trunk_pitch(now.trunk_quat)) <= sem.V0.terminate_pitch).all()
    # The evaluation generator's stream is untouched by the training branch.
    assert generate_bank(robot, 8, seed=3).hash == generate_bank(robot, 8, seed=3, generator="fall-v1").hash
    with pytest.raises(ValueError, match="unknown bank generator"):
        generate_bank(robot, 8, seed=3, generator="fall-v9")


def test_multi_robot_training_env_draws_only_training_robots():
    env = GetUpVectorEnv("GetUp-LOO-Nugus-v0", num_envs=16, **TINY)
    _, info = env.reset(seed=0)
    seen = set(info["robot"])
    for _ in range(3):
        env.reset()
        seen |= set(env._robot_names())
    assert "nugus" not in seen and len(seen) >= 5


def test_robot_option_on_slots_bound_to_robots_is_a_clear_error():
    # The warp backend binds each slot to one robot (and, on CUDA, does not check slot ids given
    # as device tensors): asking every slot of a multi-robot task to be one robot must fail before
    # any state is written. Modelled here on the CPU backend with its slots bound.
    env = GetUpVectorEnv("GetUp-LOO-Nugus-v0", num_envs=12, **TINY)
    env.reset(seed=0)
    env.core.backend.can_switch_robots = False
    before = env.core.ctrl.copy()
    with pytest.raises(ValueError, match="binds each slot to one robot.*backend='mujoco'"):
        env.reset(options={"robot": "wolfgang"})
    assert np.array_equal(env.core.ctrl, before)  # nothing was written
    obs, info = env.reset()  # each slot as its own robot still works
    assert obs.shape == (12, 27)


def test_domain_randomization_perturbs_model_fields_within_bounds():
    env = GetUpVectorEnv("GetUp-Bez3-v0", num_envs=4, **TINY)
    env.reset(seed=0)
    be = env.core.backend
    nominal = be.robots[0].model
    models = be._slot_models[0]
    assert models is not None
    mass = np.stack([m.body_mass for m in models])
    ratio = mass[:, 1:] / np.where(nominal.body_mass[1:] > 0, nominal.body_mass[1:], 1)
    moving = nominal.body_mass[1:] > 0
    assert (ratio[:, moving] >= 0.9 - 1e-12).all() and (ratio[:, moving] <= 1.1 + 1e-12).all()
    assert not np.allclose(mass, nominal.body_mass)
    plain = GetUpVectorEnv("GetUp-Bez3-v0", num_envs=4, randomize=False, **TINY)
    plain.reset(seed=0)
    assert plain.core.backend._slot_models[0] is None


def test_explicit_state_reset_and_its_errors():
    env = GetUpEnv("GetUp-OP3Rot-v0", randomize=False, **TINY)
    robot = env.core.robots[0]
    obs, info = env.reset(options={"state": {"qpos": robot.nominal_qpos, "ctrl": robot.hold_ctrl()}})
    assert info["robot"] == "op3_rot"
    assert obs[21] == pytest.approx(robot.nominal_head_height, rel=1e-3)
    with pytest.raises(ValueError, match="qpos"):
        env.reset(options={"state": {"qpos": np.zeros(3), "ctrl": robot.hold_ctrl()}})
    loo = GetUpEnv("GetUp-LOO-Bez1-v0", **TINY)
    with pytest.raises(ValueError, match="options\\['robot'\\] is required"):
        loo.reset(options={"state": {"qpos": robot.nominal_qpos, "ctrl": robot.hold_ctrl()}})


def test_fast_trunk_angles_equal_the_matrix_formulas():
    rng = np.random.default_rng(0)
    q = rng.normal(size=(64, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    mat = sem.quat_to_mat(q)
    np.testing.assert_allclose(sem.trunk_rpy_from_quat(q), sem.trunk_rpy(mat), atol=1e-12)
    np.testing.assert_allclose(sem.trunk_pitch(q), sem.trunk_rpy(mat)[:, 1], atol=1e-12)
    import mujoco

    for i in range(8):  # against MuJoCo's own quaternion convention
        m = np.zeros(9)
        mujoco.mju_quat2Mat(m, q[i])
        np.testing.assert_allclose(mat[i], m.reshape(3, 3), atol=1e-12)
    rpy, gyro = sem.observed_rpy_gyro(q, rng.normal(size=(64, 3)), sem.euler_to_mat(np.zeros((64, 3))))
    np.testing.assert_allclose(rpy, sem.trunk_rpy(mat), atol=1e-12)
