"""Training throughput (env steps/s and updates/s) beside the raw backend throughput, same run.

For each agent it measures
  * raw:   ``GetUpCore.step`` with random actions on the same backend, device and world count
           (the ceiling training sits on), in control steps/s;
  * train: one training run of ``--steps`` transitions from scratch (``agent.train``), in env
           steps/s and gradient updates/s over its wall time (set-up and compile included);
  * ratio: train / raw env steps/s.

    python benchmarks/train_throughput.py --agents ppo:gpu fastsac:gpu --backend warp --device cuda \
        --envs 4096 --steps 2000000 --json out.json
    python benchmarks/train_throughput.py --agents fastsac:cpu --envs 16 --steps 4000   # CPU
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def raw_rate(task: str, backend: str, device: str, envs: int, steps: int) -> float:
    from getup_bench.tasks.envs import make_core

    _, core = make_core(task, envs, backend=backend, device=None if backend == "mujoco" else device, seed=0)
    try:
        core.reset(np.arange(envs))
        rng = np.random.default_rng(0)
        act = rng.uniform(-6, 6, (envs, 5))
        if core.xp.__name__.endswith("torch"):
            import torch

            act = torch.as_tensor(act, device=core.backend.device)
        core.step(act)  # warm-up (kernel launch and compile)
        t = time.perf_counter()
        for _ in range(steps):
            core.step(act)
        if str(core.backend.device).startswith("cuda"):
            import torch

            torch.cuda.synchronize()
        return envs * steps / (time.perf_counter() - t)
    finally:
        core.close()


def updates_of(agent, preset: str, envs: int, steps: int) -> int:
    """Gradient updates a run of ``steps`` transitions makes (from the preset's schedule)."""
    p = agent.preset(preset)
    if agent.name == "fastsac":
        vec = math.ceil(steps / envs)
        return max(0, vec - p.learning_starts) * p.updates_per_step
    if agent.name == "ppo":
        return math.ceil(steps / (envs * p.num_steps_per_env)) * p.num_learning_epochs * p.num_mini_batches
    if hasattr(p, "gradient_steps"):  # the sb3 off-policy agents: train_freq vector steps per round
        vec = max(0, steps - p.learning_starts) // envs
        return vec // p.train_freq * p.gradient_steps
    raise SystemExit(f"no update schedule known for agent {agent.name!r}")


def main(argv: list[str] | None = None) -> int:
    from getup_bench.agents import get_agent
    from getup_bench.tasks.registry import get_spec

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--agents", nargs="+", default=["fastsac:cpu"], help="AGENT:PRESET ...")
    ap.add_argument("--task", default="GetUp-Sigmaban-v2")
    ap.add_argument("--backend", default="mujoco")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--envs", type=int, default=16)
    ap.add_argument("--steps", type=int, default=4000, help="transitions per training run")
    ap.add_argument("--raw-steps", type=int, default=50, help="vector steps of the raw measurement")
    ap.add_argument("--json", help="also write the rows here")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--parallel", type=int, default=1, metavar="N",
        help="N runs at once, each its own process with one torch thread (seeds SEED..SEED+N-1): "
             "the rows then sum their env steps/s, as N seeds of a sweep share the machine",
    )  # fmt: skip
    args = ap.parse_args(argv)
    if args.parallel > 1:
        return _parallel(args)
    raw = raw_rate(args.task, args.backend, args.device, args.envs, args.raw_steps)
    rows = []
    for item in args.agents:
        name, _, preset = item.partition(":")
        agent = get_agent(name)
        with tempfile.TemporaryDirectory() as out:
            t = time.perf_counter()
            policy = agent.train(get_spec(args.task), args.steps, args.seed, out, backend=args.backend, device=args.device,
                                 num_envs=args.envs, preset=preset or None, progress=False)  # fmt: skip
            wall = time.perf_counter() - t
        steps = int(policy.env_steps or args.steps)
        rows.append({"agent": item, "envs": args.envs, "env_steps": steps, "wall_s": wall,
                     "train_steps_per_s": steps / wall, "updates_per_s": updates_of(agent, preset or agent.default_preset, args.envs, steps) / wall,
                     "raw_steps_per_s": raw, "ratio": steps / wall / raw})  # fmt: skip
    cells = [[r["agent"], str(r["env_steps"]), f"{r['wall_s']:.1f}", f"{r['train_steps_per_s']:.0f}",
              f"{r['updates_per_s']:.1f}", f"{r['raw_steps_per_s']:.0f}", f"{r['ratio']:.3f}"] for r in rows]  # fmt: skip
    head = ["agent", "env steps", "wall s", "train env steps/s", "updates/s", "raw env steps/s", "train / raw"]
    return _report(args, "", head, cells, rows)


def _report(args: argparse.Namespace, what: str, head: list[str], cells: list[list[str]], rows: list[dict]) -> int:
    """Print the measurement as a markdown table (first column left-aligned) and write ``--json``."""
    print(f"task {args.task}, backend {args.backend}, device {args.device}, {args.envs} worlds{what}")
    print("| " + " | ".join(head) + " |")
    print("|---|" + "---:|" * (len(head) - 1))
    for c in cells:
        print("| " + " | ".join(c) + " |")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"meta": vars(args), "rows": rows}, f, indent=2)
    return 0


def _parallel(args: argparse.Namespace) -> int:
    """Run ``args.parallel`` copies of this benchmark at once and sum what they measured."""
    import os
    import subprocess

    base = ["--agents", *args.agents, "--task", args.task, "--backend", args.backend, "--device", args.device,
            "--envs", str(args.envs), "--steps", str(args.steps), "--raw-steps", str(args.raw_steps)]  # fmt: skip
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    with tempfile.TemporaryDirectory() as tmp:
        procs = []
        t = time.perf_counter()
        for i in range(args.parallel):
            out = f"{tmp}/{i}.json"
            cmd = [sys.executable, __file__, *base, "--seed", str(args.seed + i), "--json", out]
            procs.append((out, subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL)))
        if any(p.wait() for _, p in procs):
            raise SystemExit("a parallel run failed")
        wall = time.perf_counter() - t
        runs = [json.loads(Path(out).read_text())["rows"] for out, _ in procs]
    rows = []
    for j, item in enumerate(args.agents):
        mine = [r[j] for r in runs]
        rows.append({"agent": item, "parallel": args.parallel, "envs": args.envs,
                     "env_steps": sum(r["env_steps"] for r in mine), "wall_s": wall,
                     "train_steps_per_s": sum(r["train_steps_per_s"] for r in mine),
                     "per_run_steps_per_s": [r["train_steps_per_s"] for r in mine]})  # fmt: skip
    cells = [[r["agent"], str(r["parallel"]), str(r["env_steps"]), f"{r['train_steps_per_s']:.0f}",
              f"{min(r['per_run_steps_per_s']):.0f}–{max(r['per_run_steps_per_s']):.0f}"] for r in rows]  # fmt: skip
    head = ["agent", "runs", "env steps, all runs", "train env steps/s, summed", "per run, min–max"]
    return _report(args, f", {args.parallel} runs at once", head, cells, rows)


if __name__ == "__main__":
    sys.exit(main())
