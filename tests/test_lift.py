"""The trunk lift (a training aid): the force the backends hold and when the core applies it.
Its schedule in training: tests/test_agents.py; its Warp parity: tests/test_warp_parity.py."""

from __future__ import annotations

import numpy as np
import pytest

from getup_bench.backends import make_backend
from getup_bench.robots import builtin
from getup_bench.tasks import semantics as sem
from getup_bench.tasks.banks import generate_bank
from getup_bench.tasks.core import LIFT_MAX_TILT_DEG, GetUpCore
from getup_bench.tasks.spec import NO_RANDOMIZATION

N = 4


def _standing_core(robot) -> GetUpCore:
    """A v2 core whose slots all start at the nominal standing pose."""
    core = GetUpCore(make_backend("mujoco", [robot], N), [generate_bank(robot, 8, 0)], NO_RANDOMIZATION, 0, sem.V2)
    q, c = robot.nominal_qpos, robot.hold_ctrl()
    core.reset(np.arange(N), robots=[0] * N, qpos=[q] * N, ctrl=[c] * N)
    return core


def _base_height_after(core: GetUpCore, share: float, steps: int = 15) -> float:
    core.lift_share = share
    for _ in range(steps):
        core.step(np.zeros((N, 5)))
    return float(core.backend.get_qpos(0)[2])


def test_a_lift_above_the_weight_raises_the_robot_and_none_leaves_it_standing():
    robot = builtin("sigmaban")
    still = _base_height_after(_standing_core(robot), 0.0)
    assert abs(still - robot.nominal_qpos[2]) < 0.03
    assert _base_height_after(_standing_core(robot), 1.5) > still + 0.3
    assert _base_height_after(_standing_core(robot), 0.5) < still + 0.03  # half the weight: stays on its feet


def test_the_lift_is_held_only_where_the_trunk_is_near_upright_and_released_at_zero():
    robot = builtin("wolfgang")
    bank = generate_bank(robot, 64, 1)
    core = GetUpCore(make_backend("mujoco", [robot], 16), [bank], NO_RANDOMIZATION, 0, sem.V2)
    core.reset(np.arange(16), robots=[0] * 16, bank_index=np.arange(16))
    core.reset(np.arange(2), robots=[0] * 2, qpos=[robot.nominal_qpos] * 2, ctrl=[robot.hold_ctrl()] * 2)
    up_before = core.trunk_up()
    core.lift_share = 0.3
    core.step(np.zeros((16, 5)))
    weight = robot.total_mass * 9.81
    upright = up_before > np.cos(np.deg2rad(LIFT_MAX_TILT_DEG))
    assert upright[:2].all() and not upright.all()  # both cases are present
    np.testing.assert_allclose(core.backend._lift, np.where(upright, 0.3 * weight, 0.0), rtol=1e-3)
    core.reset(np.arange(1), robots=[0], qpos=[robot.nominal_qpos], ctrl=[robot.hold_ctrl()])
    assert core.backend._lift[0] == 0.0  # the reset's physics step runs without it
    core.lift_share = 0.0
    core.step(np.zeros((16, 5)))
    assert core.backend._lift is None and not core._lift_held
    core.step(np.zeros((16, 5)))  # off: the core no longer touches the backend's lift


@pytest.mark.parametrize("threads", [1, 2])
def test_a_released_lift_leaves_no_force_in_the_cpu_rollout(threads):
    """After a lift, slots stepped with zero lift follow exactly a backend that never had one."""
    robot = builtin("bez1")
    q, c = np.tile(robot.nominal_qpos, (N, 1)), np.tile(robot.hold_ctrl(), (N, 1))
    lifted, fresh = (make_backend("mujoco", [robot], N, num_threads=threads) for _ in range(2))
    lifted.set_state(np.arange(N), 0, q, c)
    lifted.set_lift(np.full(N, 50.0))
    lifted.advance(np.arange(N), 5)
    lifted.set_lift(np.zeros(N))
    assert lifted._lift is None  # released: the plain-control rollout again
    blocks = []
    for be in (lifted, fresh):
        be.set_state(np.arange(N), 0, q, c)
        ctrl = np.tile(robot.nominal_qpos[7:][robot.pitch_qpos[0] - 7], (N, 1))
        blocks.append(be.step(ctrl, ctrl + 0.1, 10, [5, 10])[0])
    np.testing.assert_array_equal(blocks[0], blocks[1])
    if threads == 1:  # with more, which data a rollout runs in is left to scheduling
        assert not any(d.xfrc_applied.any() for d in lifted._datas[0])


def test_set_lift_wants_one_force_per_slot():
    be = make_backend("mujoco", [builtin("bez1")], N)
    with pytest.raises(ValueError, match="expected 4 forces"):
        be.set_lift(np.zeros(3))
