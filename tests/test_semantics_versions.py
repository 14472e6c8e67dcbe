"""Task versions: v1's observation timing and episode length, v2's fair reward, v0 unchanged.

The differential tests against the released environment are in test_uhg_parity.py; these run
everywhere (no reference material needed).
"""

from __future__ import annotations

import numpy as np
import pytest

from getup_bench.robots import builtin
from getup_bench.tasks import semantics as sem
from getup_bench.tasks.envs import GetUpEnv
from getup_bench.tasks.registry import ROBOTS

TINY = 16


def _reward(h: float, pitch: float, H: float, s: sem.Semantics) -> float:
    zero = np.zeros((1, 5))
    one = lambda x: np.array([x], float)  # noqa: E731
    return float(sem.reward(one(h), one(pitch), zero, zero, np.zeros((1, 3)), one(H), s)[0])


def test_balance_term_pays_head_over_feet_relative_to_H_and_is_off_in_v2():
    import dataclasses

    zero, contact = np.zeros((2, 5)), np.zeros((2, 3))
    h, pitch = np.array([0.3, 0.6]), np.zeros(2)
    H = np.array([0.5, 1.0])  # two robots, the same posture relative to their height
    offset = 0.25 * H
    base = sem.reward(h * H / H, pitch, zero, zero, contact, H, sem.V2)
    assert np.array_equal(sem.reward(h, pitch, zero, zero, contact, H, sem.V2, offset), base)
    s = dataclasses.replace(sem.V2, fair_balance_weight=2.0, fair_balance_sigma=0.25)
    balanced = sem.reward(h, pitch, zero, zero, contact, H, s, offset)
    np.testing.assert_allclose(
        balanced - sem.reward(h, pitch, zero, zero, contact, H, s, 10 * H), 2 * np.exp(-0.5)
    )
    with_v1 = dataclasses.replace(sem.V1, fair_balance_weight=2.0)  # only the fair reward has it
    assert np.array_equal(
        sem.reward(h, pitch, zero, zero, contact, H, with_v1, offset),
        sem.reward(h, pitch, zero, zero, contact, H, sem.V1),
    )


def test_readings_measure_head_over_feet_horizontally():
    block = np.zeros((1, max(s.stop for s in sem.BLOCK_SLICES.values())))
    b = sem.BLOCK_SLICES
    block[0, b["head_pos"]] = [0.3, 0.4, 0.5]
    block[0, b["left_foot_pos"]] = [0.0, 0.1, 0.0]
    block[0, b["right_foot_pos"]] = [0.0, -0.1, 0.02]
    np.testing.assert_allclose(sem.Readings.parse(block).head_over_feet, [0.5])


def test_v2_pays_every_robot_the_same_premium_for_standing():
    premium = {}
    for name in ROBOTS:
        H = sem.nominal_head_height(builtin(name), sem.V2)
        stand, sit = _reward(H, 0.0, H, sem.V2), _reward(0.6 * H, 0.0, H, sem.V2)
        premium[name] = stand - sit
        # lying (head at a quarter of H) earns the action terms (0.25) and nearly nothing else
        assert _reward(0.25 * H, 1.4, H, sem.V2) == pytest.approx(0.25, abs=0.005)
        assert _reward(0.45 * H, 0.0, H, sem.V2) < _reward(0.55 * H, 0.0, H, sem.V2) - 0.9  # the gate
    values = np.array(list(premium.values()))
    assert np.ptp(values) < 1e-9 and values.min() > 1.5
    v1 = [_reward(H, 0, H, sem.V1) - _reward(0.6 * H, 0, H, sem.V1) for H in sem.RELEASED_HEAD_HEIGHTS.values()]
    assert max(v1) / min(v1) > 3  # what v2 fixes: v1 pays the tall robots far less for standing


def test_versions_differ_only_where_documented():
    v0, v1, v2 = sem.V0, sem.V1, sem.V2
    assert (v0.max_steps, v1.max_steps) == (100, 101) and v0.taps == (1, 11, 25) and v1.taps == (1, 12, 25)
    same = {"version", "reward"}
    assert {k: v for k, v in vars(v1).items() if k not in same} == {k: v for k, v in vars(v2).items() if k not in same}
    assert (v0.up_target, v0.obs_previous_action, v0.gyro_delayed) == (0.99990, False, True)
    with pytest.raises(ValueError, match="v0, v1, v2"):
        sem.semantics_of("v9")


@pytest.mark.parametrize("version", ["v0", "v1"])
def test_observation_timing(version):
    """v1 shows the action before the one just applied, q after the last integration, 101 steps."""
    env = GetUpEnv(f"GetUp-Bez1-{version}", split="eval")
    try:
        env.reset(seed=0)
        core = env.core
        a1, a2 = np.full(5, 1.0, np.float32), np.full(5, -2.0, np.float32)
        o1 = env.step(a1)[0]
        o2 = env.step(a2)[0]
        robot = core.robots[0]
        q_now = core.backend.get_qpos(0)[robot.pitch_qpos[0]]
        if version == "v1":
            assert np.all(o1[-5:] == 0) and np.allclose(o2[-5:], a1)
            assert np.allclose(o2[:5], q_now, atol=1e-6)
        else:
            assert np.allclose(o1[-5:], a1) and np.allclose(o2[-5:], a2)
            assert not np.allclose(o2[:5], q_now, atol=1e-6)  # v0 reads the joints 2 ms earlier
        steps, done = 2, False
        while not done:
            _, _, term, trunc, _ = env.step(np.zeros(5, np.float32))
            steps += 1
            done = term or trunc
        assert term or steps == (101 if version == "v1" else 100)
    finally:
        env.close()


def test_v1_success_heights_are_the_released_table():
    for name, H in sem.RELEASED_HEAD_HEIGHTS.items():
        robot = builtin(name)
        assert sem.nominal_head_height(robot, sem.V1) == H
        assert sem.nominal_head_height(robot, sem.V0) == robot.nominal_head_height
        assert abs(robot.nominal_head_height / H - 1) < 0.02  # the models agree within 2 %


def test_cpu_backend_step_does_not_depend_on_the_other_slots():
    """Each control step starts from a zero solver warm start, not another slot's (batch-independent)."""
    from getup_bench.backends.mujoco_cpu import MujocoCPUBackend
    from getup_bench.tasks.envs import task_banks
    from getup_bench.tasks.registry import get_spec

    robot = builtin("wolfgang")
    bank = task_banks(get_spec("GetUp-Wolfgang-v1"), [robot], "eval")[0]
    rng = np.random.default_rng(0)
    targets = rng.uniform(-1, 1, (8, 5))

    def run(order):
        be = MujocoCPUBackend([robot], 8, num_threads=1)
        be.set_state(np.arange(8), 0, bank.qpos[order], bank.ctrl[order])
        c0 = bank.ctrl[order][:, robot.pitch_actuators[0]]
        blocks = [be.step(c0, c0 + targets[order], 25, (25,))[0] for _ in range(3)]
        return np.concatenate(blocks, axis=0), be.read_q()

    a_blocks, a_q = run(np.arange(8))
    rev = np.arange(8)[::-1]
    b_blocks, b_q = run(rev)
    assert np.array_equal(a_blocks[:, rev], b_blocks) and np.array_equal(a_q[rev], b_q)


def test_eval_split_walks_the_bank_in_order_and_is_the_protocol():
    """100 resets of gym.make(..., split="eval") visit each evaluation state once, in order, and
    reproduce the evaluator's episodes for the same policy."""
    import gymnasium as gym

    from getup_bench.eval.evaluate import run_episodes
    from getup_bench.tasks.envs import make_core

    w = np.random.default_rng(0).normal(0, 0.3, (27, 5))
    policy = lambda obs: np.tanh(np.asarray(obs, np.float64) @ w) * 2.0  # noqa: E731 - deterministic
    env = gym.make("getup_bench:GetUp-Bez1-v1", split="eval")
    u = env.unwrapped
    bank = u.core.banks[0]
    pitch = u.core.robots[0].pitch_actuators[0]
    n = u.episodes_per_cycle
    assert n == len(bank) == 100
    returns, success = np.zeros(n), np.zeros(n, bool)
    obs, _ = env.reset(seed=0)
    for ep in range(n):
        if ep:
            obs, _ = env.reset()
        assert np.allclose(obs[10:15], bank.ctrl[ep, pitch], atol=1e-6), f"episode {ep} is not state {ep}"
        done = False
        while not done:
            obs, r, term, trunc, info = env.step(policy(obs[None])[0].astype(np.float32))
            returns[ep] += r
            done = term or trunc
        success[ep] = info["is_success"]
    env.close()
    _, core = make_core("GetUp-Bez1-v1", n, split="eval", seed=0)
    ref = run_episodes(core, policy, np.arange(n))
    core.close()
    assert np.array_equal(success, ref["success"])
    # float32 observations either way; time ratios are drawn per episode by different streams
    assert np.allclose(returns, ref["return"], rtol=0.05, atol=1.0)
    with pytest.raises(ValueError, match=r"bank_index'\] must be an int in \[0, 100\)"):
        gym.make("getup_bench:GetUp-Bez1-v1", split="eval").reset(options={"bank_index": 100})
    with pytest.raises(ValueError, match="unknown reset options"):
        gym.make("getup_bench:GetUp-Bez1-v1", split="eval").reset(options={"bank": 3})


def test_core_pays_the_balance_term_only_when_it_is_on():
    import dataclasses

    from getup_bench.backends import make_backend
    from getup_bench.tasks.core import GetUpCore
    from getup_bench.tasks.envs import task_banks
    from getup_bench.tasks.registry import get_spec
    from getup_bench.tasks.spec import NO_RANDOMIZATION

    robot = builtin("sigmaban")
    bank = task_banks(get_spec("GetUp-Sigmaban-v2"), [robot], "eval")[0]
    balanced = dataclasses.replace(sem.V2, fair_balance_weight=2.0, fair_balance_sigma=0.3)
    rewards = []
    for s in (sem.V2, balanced):
        core = GetUpCore(make_backend("mujoco", [robot], 4), [bank], NO_RANDOMIZATION, seed=0, semantics=s)
        core.reset(np.arange(4), robots=np.zeros(4, dtype=np.int64), bank_index=np.arange(4))
        rewards.append(np.stack([np.asarray(core.step(np.zeros((4, 5))).reward) for _ in range(3)]))
        core.close()
    extra = rewards[1] - rewards[0]
    assert sem.V2.balance_term is False and balanced.balance_term is True
    assert np.all(extra > 0) and np.all(extra <= 2.0) and np.ptp(extra) > 0
