"""Per-step reward of lying, sitting upright and standing for every built-in robot, under v1 and v2.

Computed from the models and the evaluation banks, with zero action and no self-contact (the
action, smoothness and collision terms then add their maximum, 0.25):

* lying: the median over the robot's 100 evaluation start states (head height and trunk pitch of
  each state as it lies);
* sitting upright: head at 0.6 of the nominal standing height H, trunk upright;
* standing: the nominal pose (its head height and trunk pitch);
* leaning forward: head at 0.45 H, trunk pitched 45° forward, the posture a robot passes through
  between sitting and standing (its "dip" is sitting minus leaning: what the rise first costs).

Prints the markdown tables of docs/task-v2.md.

    .venv/bin/python tools/reward_table.py
"""

from __future__ import annotations

import mujoco
import numpy as np

from getup_bench.robots import builtin
from getup_bench.tasks import semantics as sem
from getup_bench.tasks.envs import task_banks
from getup_bench.tasks.registry import ROBOT_TOKENS, ROBOTS, get_spec

SITTING = 0.6  # head height of "sitting upright", as a fraction of H
LEANING = (0.45, np.deg2rad(45.0))  # head height (fraction of H) and trunk pitch of "leaning forward"


def pose_h_pitch(robot, qpos: np.ndarray) -> tuple[float, float]:
    """Head height (task formula) and trunk pitch of ``robot`` posed at ``qpos``."""
    m = robot.model
    d = mujoco.MjData(m)
    d.qpos[:] = qpos
    mujoco.mj_forward(m, d)
    block = d.sensordata[robot.block_start :][None]
    r = sem.Readings.parse(block)
    return float(sem.head_height(r.head_z, r.feet_z)[0]), float(sem.trunk_pitch(r.trunk_quat)[0])


def step_reward(h: float, pitch: float, H: float, semantics: sem.Semantics) -> float:
    zero = np.zeros((1, sem.ACT_DIM))
    contact = np.zeros((1, 3))
    arr = lambda x: np.array([x], dtype=float)  # noqa: E731
    return float(sem.reward(arr(h), arr(pitch), zero, zero, contact, arr(H), semantics)[0])


def rows() -> list[dict]:
    out = []
    for name in ROBOTS:
        robot = builtin(name)
        spec = get_spec(f"GetUp-{ROBOT_TOKENS[name]}-v1")
        bank = task_banks(spec, [robot], "eval", progress=True)[0]
        H = sem.nominal_head_height(robot, sem.V1)
        lying = [pose_h_pitch(robot, q) for q in bank.qpos]
        stand = pose_h_pitch(robot, robot.nominal_qpos)
        row = {"robot": name, "H": H}
        for s in (sem.V1, sem.V2):
            lie = float(np.median([step_reward(h, p, H, s) for h, p in lying]))
            sit = step_reward(SITTING * H, 0.0, H, s)
            up = step_reward(*stand, H, s)
            lean = step_reward(LEANING[0] * H, LEANING[1], H, s)
            row[s.version] = (lie, sit, up, lean)
        out.append(row)
    return out


def main() -> None:
    table = rows()
    print("| robot | H (m) | v1 lying | v1 sitting | v1 standing | v1 premium | v2 lying | v2 sitting | v2 standing | v2 premium |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in table:
        cells = [f"{r['H']:.3f}"]
        for v in ("v1", "v2"):
            lie, sit, up, _ = r[v]
            cells += [f"{lie:.2f}", f"{sit:.2f}", f"{up:.2f}", f"**{up - sit:.2f}**"]
        print(f"| {r['robot']} | " + " | ".join(cells) + " |")
    print()
    print("| robot | v1 sitting | v1 leaning | v1 dip | v2 sitting | v2 leaning | v2 dip |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    for r in table:
        cells = []
        for v in ("v1", "v2"):
            _, sit, _, lean = r[v]
            cells += [f"{sit:.2f}", f"{lean:.2f}", f"**{sit - lean:.2f}**"]
        print(f"| {r['robot']} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
