"""Control steps/s of the MuJoCo-Warp backend vs raw ``mujoco_warp.step`` and the CPU backend.

For each robot and world count: the full task loop on the warp backend (``GetUpCore.step`` with
random actions, plus resets of terminated worlds, as the vector env does), raw physics (25
graph-captured ``mujoco_warp.step`` calls on the same model, world count and buffer sizes, from the
same fallen states), and the CPU backend on this machine's cores. Prints a table and writes JSON.

    python benchmarks/warp_throughput.py --uhg-dir PATH --out results.json
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
import traceback
import warnings

import numpy as np


def _sync(torch) -> None:
    if torch.cuda.is_available():
        torch.cuda.synchronize()


def _robot(name: str, uhg_dir: str | None):
    from getup_bench.robots import builtin, load

    if name.startswith("uhg:"):
        if uhg_dir is None:
            raise SystemExit(f"{name} needs --uhg-dir (folder with the upstream scene_*.xml and meshes)")
        return load(name, assets_dir=uhg_dir)
    return builtin(name)


def bench_env(robot, bank, backend: str, nworld: int, steps: int, warmup: int, device=None) -> dict:
    """Task-loop control steps/s (step + reset of finished worlds) on ``backend``."""
    import torch

    from getup_bench.backends import make_backend
    from getup_bench.tasks.core import GetUpCore
    from getup_bench.tasks.spec import NO_RANDOMIZATION

    be = make_backend(backend, [robot], nworld, device=device)
    core = GetUpCore(be, [bank], NO_RANDOMIZATION, seed=0)
    xp = core.xp
    core.reset(np.arange(nworld))
    gen = np.random.default_rng(0)
    if backend == "warp":
        acts = [torch.rand((nworld, 5), device=be.device, dtype=torch.float64) * 6 - 3 for _ in range(8)]
    else:
        acts = [gen.uniform(-3, 3, (nworld, 5)) for _ in range(8)]
    resets = 0

    def one(i: int) -> int:
        res = core.step(acts[i % len(acts)])
        done = xp.nonzero(res.terminated | res.truncated)[0]
        if int(done.shape[0]):
            core.reset(done)
        return int(done.shape[0])

    for i in range(warmup):
        one(i)
    _sync(torch)
    t0 = time.perf_counter()
    for i in range(steps):
        resets += one(i)
    _sync(torch)
    dt = time.perf_counter() - t0
    out = {"steps_per_s": nworld * steps / dt, "seconds": dt, "resets_per_step": resets / steps}
    if backend == "warp":
        out["nconmax"], out["njmax"] = be.nconmax[0], be.njmax[0]
    be.close()
    return out


def bench_raw(
    robot, bank, nworld: int, steps: int, warmup: int, nconmax: int, njmax: int, substeps: int
) -> dict:
    """Raw ``mujoco_warp.step`` throughput (25 steps graph-captured), in control steps/s."""
    import mujoco_warp as mjw
    import torch
    import warp as wp

    m = mjw.put_model(robot.model)
    m.opt.warn_overflow = 0
    d = mjw.make_data(robot.model, nworld=nworld, nconmax=nconmax, njmax=njmax)
    idx = np.arange(nworld) % len(bank)
    wp.to_torch(d.qpos)[:] = torch.as_tensor(
        bank.qpos[idx], dtype=torch.float32, device=wp.device_to_torch(d.qpos.device)
    )
    wp.to_torch(d.ctrl)[:] = torch.as_tensor(
        bank.ctrl[idx], dtype=torch.float32, device=wp.device_to_torch(d.qpos.device)
    )

    def body():
        for _ in range(substeps):
            mjw.step(m, d)

    body()
    graph = None
    if d.qpos.device.is_cuda:
        with wp.ScopedCapture(force_module_load=False) as cap:
            body()
        graph = cap.graph
    run = (lambda: wp.capture_launch(graph)) if graph is not None else body
    for _ in range(warmup):
        run()
    wp.synchronize()
    t0 = time.perf_counter()
    for _ in range(steps):
        run()
    wp.synchronize()
    dt = time.perf_counter() - t0
    overflow = int(d.overflow.numpy().any())
    return {"steps_per_s": nworld * steps / dt, "seconds": dt, "overflow": overflow}


def main(argv=None) -> int:
    from getup_bench.robots import BUILTIN_ROBOTS

    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--robots", nargs="*", default=list(BUILTIN_ROBOTS))
    p.add_argument(
        "--uhg-dir", default=None, help="upstream models folder: adds uhg:wolfgang and uhg:sigmaban"
    )
    p.add_argument("--worlds", nargs="*", type=int, default=[1024, 4096, 8192])
    p.add_argument("--steps", type=int, default=20, help="timed control steps")
    p.add_argument("--warmup", type=int, default=3)
    p.add_argument("--cpu-envs", type=int, default=256, help="envs of the CPU-backend run (0: skip)")
    p.add_argument("--cpu-steps", type=int, default=10)
    p.add_argument("--bank-size", type=int, default=32)
    p.add_argument("--device", default=None)
    p.add_argument("--budget-s", type=float, default=float("inf"), help="stop starting new robots after this")
    p.add_argument("--out", default=None, help="JSON output path")
    args = p.parse_args(argv)

    import torch
    import warp as wp

    from getup_bench.backends.warp import buffer_sizes, resolve_device
    from getup_bench.eval.banks import generate_bank

    warnings.simplefilter("ignore")
    device = resolve_device(args.device)
    robots = list(args.robots) + (["uhg:wolfgang", "uhg:sigmaban"] if args.uhg_dir else [])
    card = torch.cuda.get_device_name(device) if device.startswith("cuda") else platform.processor() or "cpu"
    meta = {
        "device": device,
        "card": card,
        "cpu_cores": os.cpu_count(),
        "warp": wp.__version__,
        "command": " ".join(sys.argv),
        "steps": args.steps,
    }
    rows: list[dict] = []
    start = time.perf_counter()

    def dump():
        if args.out:
            with open(args.out, "w") as f:
                json.dump({"meta": meta, "rows": rows}, f, indent=1)

    for name in robots:
        if time.perf_counter() - start > args.budget_s:
            print(f"budget spent, skipping {name}", flush=True)
            continue
        robot = _robot(name, args.uhg_dir)
        bank = generate_bank(robot, args.bank_size, 0)
        nconmax, njmax = buffer_sizes(robot)
        cpu = None
        if args.cpu_envs:
            cpu = bench_env(robot, bank, "mujoco", args.cpu_envs, args.cpu_steps, 1)
        for nw in args.worlds:
            t = time.perf_counter()
            try:
                env = bench_env(robot, bank, "warp", nw, args.steps, args.warmup, device)
                raw = bench_raw(robot, bank, nw, args.steps, args.warmup, nconmax, njmax, 25)
            except Exception as exc:  # record and go on: one failing model must not end the run
                traceback.print_exc()
                rows.append({"robot": name, "worlds": nw, "error": repr(exc)})
                dump()
                continue
            row = {
                "robot": name,
                "worlds": nw,
                "env_steps_per_s": env["steps_per_s"],
                "raw_steps_per_s": raw["steps_per_s"],
                "env_overhead": raw["steps_per_s"] / env["steps_per_s"] - 1.0,
                "resets_per_step": env["resets_per_step"],
                "cpu_steps_per_s": cpu["steps_per_s"] if cpu else None,
                "cpu_envs": args.cpu_envs,
                "warp_over_cpu": env["steps_per_s"] / cpu["steps_per_s"] if cpu else None,
                "nconmax": nconmax,
                "njmax": njmax,
                "raw_overflow": raw["overflow"],
                "wall_s": time.perf_counter() - t,
            }
            rows.append(row)
            dump()
            print(
                f"{name:>13} {nw:>6} env {row['env_steps_per_s']:>10.0f}/s raw {row['raw_steps_per_s']:>10.0f}/s "
                f"overhead {100 * row['env_overhead']:5.1f}% cpu {row['cpu_steps_per_s'] or 0:>8.0f}/s "
                f"({row['wall_s']:.0f}s)",
                flush=True,
            )
    print(
        f"\n{meta['card']} ({device}), {meta['cpu_cores']} CPU cores, control steps/s (25 physics steps each)"
    )
    print(
        f"| robot | worlds | env | raw mujoco_warp | env overhead | CPU backend ({args.cpu_envs} envs) | env / CPU |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        if "error" in r:
            print(f"| {r['robot']} | {r['worlds']} | error: {r['error'][:60]} | | | | |")
            continue
        cpu_s = f"{r['cpu_steps_per_s']:.0f}" if r["cpu_steps_per_s"] else "-"
        ratio = f"{r['warp_over_cpu']:.2f}x" if r["warp_over_cpu"] else "-"
        print(
            f"| {r['robot']} | {r['worlds']} | {r['env_steps_per_s']:.0f} | {r['raw_steps_per_s']:.0f} | "
            f"{100 * r['env_overhead']:.1f}% | {cpu_s} | {ratio} |"
        )
    dump()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
