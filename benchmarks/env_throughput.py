"""CPU env throughput: control steps/s of the batched env next to raw MuJoCo physics, same run.

For each robot and batch size it measures
  * env:      GetUpVectorEnv.step (training settings: domain randomization, autoreset) with
              random actions, in control steps/s (1 control step = 25 physics steps);
  * raw:      mujoco.rollout of the same model, batch size and thread count with constant ctrl,
              in physics steps/s (the ceiling the env sits on);
  * overhead: 1 - env physics rate / raw physics rate (target <= 20 %);
  * naive:    a reference loop built the way the released upstream env works (compile the model
              from XML at every reset, one Python-level mj_step per substep, Python obs/reward),
              measured here on the same robot (target: env >= 10x naive per core).

    python benchmarks/env_throughput.py                      # all built-in robots, 1 thread
    python benchmarks/env_throughput.py --robots wolfgang --envs 1,16,64 --threads 1 --json out.json
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

import mujoco
import numpy as np
from mujoco import rollout as mj_rollout

from getup_bench import robots as robot_lib
from getup_bench.eval.banks import load_or_build
from getup_bench.tasks import ROBOT_TOKENS
from getup_bench.tasks import semantics as sem
from getup_bench.tasks.envs import GetUpVectorEnv

SUBSTEPS = sem.V0.substeps


def env_rate(robot: str, num_envs: int, steps: int, seed: int = 0) -> float:
    env = GetUpVectorEnv(f"GetUp-{ROBOT_TOKENS[robot]}-v0", num_envs=num_envs, seed=seed, train_bank_size=256)
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    actions = rng.uniform(-2 * np.pi, 2 * np.pi, size=(steps, num_envs, 5))
    for a in actions[:5]:  # warm-up
        env.step(a)
    t = time.perf_counter()
    for a in actions:
        env.step(a)
    dt = time.perf_counter() - t
    env.close()
    return steps * num_envs / dt


def raw_rate(robot: robot_lib.Robot, num_envs: int, steps: int, threads: int) -> float:
    m = robot.model
    bank = load_or_build(robot, "train", 0, 256)
    full = mujoco.mjtState.mjSTATE_FULLPHYSICS
    d = mujoco.MjData(m)
    base = np.empty(mujoco.mj_stateSize(m, full))
    mujoco.mj_getState(m, d, base, full)
    state = np.tile(base, (num_envs, 1))
    state[:, 1 : 1 + m.nq] = bank.qpos[np.arange(num_envs) % len(bank)]
    control = np.repeat(bank.ctrl[np.arange(num_envs) % len(bank)][:, None, :], SUBSTEPS, axis=1)
    datas = [mujoco.MjData(m) for _ in range(threads)]
    with mj_rollout.Rollout(nthread=threads if threads > 1 else 0) as pool:
        pool.rollout(m, datas, state, control)  # warm-up
        t = time.perf_counter()
        for _ in range(steps):
            states, _ = pool.rollout(m, datas, state, control)
            state = states[:, -1]
        dt = time.perf_counter() - t
    return steps * num_envs * SUBSTEPS / dt


def naive_rate(robot: robot_lib.Robot, episodes: int = 3, steps: int = 100) -> float:
    """Control steps/s of a single env written like the upstream one (recompile per reset, Python loop)."""
    bank = load_or_build(robot, "train", 0, 256)
    lo, hi = robot.pitch_ctrlrange[:, 0], robot.pitch_ctrlrange[:, 1]
    rng = np.random.default_rng(0)
    sid = {}
    n = 0
    t = time.perf_counter()
    for ep in range(episodes):
        m = mujoco.MjModel.from_xml_string(robot.xml)  # upstream compiles a fresh model every reset
        d = mujoco.MjData(m)
        for name in ("trunk", "head", "left_foot", "right_foot"):
            sid[name] = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, name)
        d.qpos[:] = bank.qpos[ep]
        d.ctrl[:] = bank.ctrl[ep]
        mujoco.mj_step(m, d)
        ctrl = d.ctrl[robot.pitch_actuators[0]].copy()
        hist = []
        for _ in range(steps):
            a = rng.uniform(-2 * np.pi, 2 * np.pi, 5)
            target = np.clip(np.clip(ctrl + a * 0.05, ctrl - 0.314, ctrl + 0.314), lo, hi)
            for k in range(1, SUBSTEPS + 1):
                c = ctrl + k / SUBSTEPS * (target - ctrl)
                d.ctrl[robot.pitch_actuators[0]] = c
                d.ctrl[robot.pitch_actuators[1]] = c
                mujoco.mj_step(m, d)
                hist.append((d.qpos[robot.pitch_qpos[0]].copy(), d.site_xmat[sid["trunk"]].copy()))
                hist = hist[-25:]
            ctrl = target
            force = 0.0
            for i in range(d.ncon):  # upstream sums contact forces in a Python loop
                c = d.contact[i]
                if c.geom1 != robot.floor_geom and c.geom2 != robot.floor_geom:
                    f = np.zeros(6)
                    mujoco.mj_contactForce(m, d, i, f)
                    force += np.linalg.norm(f[:3])
            n += 1
    return n / (time.perf_counter() - t)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--robots", default=",".join(robot_lib.BUILTIN_ROBOTS))
    p.add_argument("--envs", default="1,16,64")
    p.add_argument("--steps", type=int, default=100, help="control steps per measurement")
    p.add_argument("--threads", type=int, default=1, help="MuJoCo threads (1 = per-core figures)")
    p.add_argument("--json", help="write the measurements here")
    args = p.parse_args()
    os.environ["GETUP_BENCH_THREADS"] = str(args.threads)
    rows = []
    print(
        f"threads={args.threads}  cpu={platform.processor() or platform.machine()}  mujoco={mujoco.__version__}"
    )
    header = f"{'robot':10s} {'envs':>5s} {'env ctrl/s':>11s} {'raw phys/s':>11s} {'overhead':>9s} {'vs naive':>9s}"
    print(header)
    for name in args.robots.split(","):
        robot = robot_lib.builtin(name)
        naive = naive_rate(robot)
        for n in (int(x) for x in args.envs.split(",")):
            env = env_rate(name, n, args.steps)
            raw = raw_rate(robot, n, args.steps, min(args.threads, n))
            overhead = 1 - env * SUBSTEPS / raw
            speedup = env / naive / args.threads
            rows.append(
                {
                    "robot": name,
                    "num_envs": n,
                    "threads": args.threads,
                    "env_ctrl_steps_per_s": env,
                    "raw_physics_steps_per_s": raw,
                    "overhead": overhead,
                    "naive_ctrl_steps_per_s": naive,
                    "speedup_vs_naive_per_core": speedup,
                }
            )
            print(f"{name:10s} {n:5d} {env:11.0f} {raw:11.0f} {overhead:9.1%} {speedup:8.1f}x")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"threads": args.threads, "mujoco": mujoco.__version__, "rows": rows}, f, indent=2)


if __name__ == "__main__":
    main()
