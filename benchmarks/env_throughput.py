"""CPU env throughput: control steps/s of the batched env next to raw MuJoCo physics, same run.

For each robot and batch size it measures
  * env:      GetUpVectorEnv.step (training settings: domain randomization, autoreset) with
              random actions, in control steps/s (1 control step = 25 physics steps);
  * raw:      the same physics without the task layer: every mujoco.rollout call the backend made
              (states, models, ramped controls) recorded on an identical seeded run and replayed,
              in physics steps/s (the ceiling the env sits on);
  * overhead: 1 - env physics rate / raw physics rate (target <= 20 %);
  * naive:    a reference loop built the way the released upstream env works (compile the model
              from XML at every reset, one Python-level mj_step per substep, Python obs/reward),
              measured here on the same robot (target: env >= 10x naive per core).

    python benchmarks/env_throughput.py                      # all built-in robots, 1 thread
    python benchmarks/env_throughput.py --robots wolfgang --envs 1,16,64 --threads 1 --json out.json
    python benchmarks/env_throughput.py --uhg-dir ../shared/robots/uhg    # adds the upstream reference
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
from getup_bench.tasks import ROBOT_TOKENS
from getup_bench.tasks import semantics as sem
from getup_bench.tasks.banks import load_or_build
from getup_bench.tasks.envs import GetUpVectorEnv

SUBSTEPS = sem.V0.substeps


def env_and_raw_rates(
    robot: str, num_envs: int, steps: int, seed: int = 0, repeats: int = 3
) -> tuple[float, float]:
    """(env control steps/s, raw physics steps/s) on the same trajectories, best of ``repeats``.

    Every env run starts from one seed. One run also records each ``rollout`` call the backend
    makes (models, initial states, 25 ramped controls); replaying those calls straight through
    ``mujoco.rollout`` is the raw physics of exactly the same work, minus the task layer.
    """
    actions = np.random.default_rng(seed).uniform(-2 * np.pi, 2 * np.pi, size=(steps + 5, num_envs, 5))
    calls: list = []

    def run_env(record: bool) -> float:
        env = GetUpVectorEnv(
            f"GetUp-{ROBOT_TOKENS[robot]}-v0", num_envs=num_envs, seed=seed, train_bank_size=256
        )
        env.reset(seed=seed)
        for a in actions[:5]:  # warm-up
            env.step(a)
        be, run = env.core.backend, env.core.backend._run
        if record:

            def recording_run(r, ids, control):
                calls.append((be._models_for(r, ids), be._datas[r], be._state[r][ids].copy(), control.copy()))
                return run(r, ids, control)

            be._run = recording_run
        t = time.perf_counter()
        for a in actions[5:]:
            env.step(a)
        return time.perf_counter() - t

    env_s = min(run_env(record=False) for _ in range(repeats))
    run_env(record=True)
    physics_steps = sum(c[3].shape[0] * c[3].shape[1] for c in calls)
    raw_s = float("inf")
    threads = len(calls[0][1])  # the backend's thread count
    with mj_rollout.Rollout(nthread=threads if threads > 1 else 0) as pool:
        for _ in range(repeats):
            t = time.perf_counter()
            for models, datas, state, control in calls:
                pool.rollout(models, datas, state, control)
            raw_s = min(raw_s, time.perf_counter() - t)
    return steps * num_envs / env_s, physics_steps / raw_s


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
    p.add_argument(
        "--uhg-dir",
        help="upstream model folder (e.g. ../shared/robots/uhg): also time the naive loop on the official "
        "wolfgang model, i.e. the released env's own cost, for the 'vs upstream' column",
    )
    args = p.parse_args()
    os.environ["GETUP_BENCH_THREADS"] = str(args.threads)
    rows = []
    print(
        f"threads={args.threads}  cpu={platform.processor() or platform.machine()}  mujoco={mujoco.__version__}"
    )
    upstream = None
    if args.uhg_dir:
        upstream = naive_rate(robot_lib.load("uhg:wolfgang", assets_dir=args.uhg_dir))
        print(f"naive loop on the official wolfgang model (upstream-style env): {upstream:.0f} ctrl steps/s")
    header = f"{'robot':10s} {'envs':>5s} {'env ctrl/s':>11s} {'raw phys/s':>11s} {'overhead':>9s} {'vs naive':>9s}"
    print(header + ("  vs upstream wolfgang" if upstream else ""))
    for name in args.robots.split(","):
        robot = robot_lib.builtin(name)
        naive = naive_rate(robot)
        for n in (int(x) for x in args.envs.split(",")):
            env, raw = env_and_raw_rates(name, n, args.steps)
            overhead = 1 - env * SUBSTEPS / raw
            speedup = env / naive / args.threads
            vs_upstream = env / upstream / args.threads if upstream and name == "wolfgang" else None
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
                    "speedup_vs_upstream_wolfgang_per_core": vs_upstream,
                }
            )
            extra = f"  {vs_upstream:8.1f}x" if vs_upstream else ""
            print(f"{name:10s} {n:5d} {env:11.0f} {raw:11.0f} {overhead:9.1%} {speedup:8.1f}x{extra}")
    if args.json:
        meta = {"threads": args.threads, "mujoco": mujoco.__version__, "naive_upstream_wolfgang": upstream}
        with open(args.json, "w") as f:
            json.dump({**meta, "rows": rows}, f, indent=2)


if __name__ == "__main__":
    main()
