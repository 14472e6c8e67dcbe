"""CrossQ updates/s with sb3-contrib's BatchRenorm beside the two-pass variance, same run.

Builds the ``crossq`` preset's model (default ``cpu``) on its task, fills the replay buffer with
random transitions, and times ``model.train`` (the gradient updates only) with every layer as
sb3-contrib ships it and then with :class:`~getup_bench.agents.batch_renorm.TwoPassBatchRenorm1d`,
alternating rounds so both see the same machine load; one torch thread, as a training seed uses.

    python benchmarks/batch_renorm.py --updates 300 --rounds 3 --json out.json
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np


def timed_updates(model, updates: int) -> float:
    t = time.perf_counter()
    model.train(gradient_steps=updates, batch_size=model.batch_size)
    return updates / (time.perf_counter() - t)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", default="cpu")
    ap.add_argument("--task", default="GetUp-Sigmaban-v2")
    ap.add_argument("--updates", type=int, default=300, help="gradient updates per timing")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--json", help="write the rates here")
    args = ap.parse_args(argv)

    import torch
    from sb3_contrib import CrossQ
    from sb3_contrib.common.torch_layers import BatchRenorm1d

    from getup_bench.agents.base import get_agent
    from getup_bench.agents.batch_renorm import TwoPassBatchRenorm1d, use_two_pass_batch_renorm
    from getup_bench.agents.sb3 import SB3VecEnv
    from getup_bench.tasks.envs import GetUpVectorEnv

    torch.set_num_threads(1)
    preset = get_agent("crossq").preset(args.preset)
    env = SB3VecEnv(GetUpVectorEnv(args.task, num_envs=preset.num_envs, seed=0))
    model = CrossQ("MlpPolicy", env, seed=0, device="cpu", verbose=0, **preset.kwargs())
    model._setup_learn(preset.learning_starts)
    rng = np.random.default_rng(0)
    obs = env.reset()
    for _ in range(max(preset.batch_size, 2000) // preset.num_envs):
        act = rng.uniform(-1, 1, (preset.num_envs, 5)).astype(np.float32)
        nxt, rew, done, infos = env.step(act)
        model.replay_buffer.add(obs, nxt, act, rew, done, infos)
        obs = nxt
    layers = [m for m in model.policy.modules() if isinstance(m, BatchRenorm1d)]
    rates: dict[str, list[float]] = {"sb3-contrib": [], "two-pass": []}
    timed_updates(model, 20)  # warm-up
    for _ in range(args.rounds):
        for name in rates:
            for layer in layers:
                layer.__class__ = BatchRenorm1d
            if name == "two-pass":
                use_two_pass_batch_renorm(model.policy)
                assert all(type(m) is TwoPassBatchRenorm1d for m in layers)
            rates[name].append(timed_updates(model, args.updates))
    env.close()
    best = {name: max(r) for name, r in rates.items()}
    ratio = best["two-pass"] / best["sb3-contrib"]
    for name, r in rates.items():
        print(f"{name:12s} {best[name]:7.1f} updates/s (rounds: {', '.join(f'{x:.1f}' for x in r)})")
    print(f"ratio two-pass / sb3-contrib: {ratio:.2f} ({len(layers)} BatchRenorm layers, preset {args.preset})")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"preset": args.preset, "task": args.task, "updates": args.updates, "rates": rates, "ratio": ratio}, f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
