"""Control steps/s of the MuJoCo-Warp backend vs raw ``mujoco_warp.step`` and the CPU backend.

For each robot and world count (1 control step = 25 physics steps of every world):

* **env**: the full task loop on the warp backend -- ``GetUpCore.step`` with random actions
  (U(-3, 3) rad/s, no domain randomization) plus ``GetUpCore.reset`` of the worlds that ended, as
  the vector env does -- timed with no syncs but one at each end.
* **raw**: the same physics work without the backend and task layer. The same ``put_model`` (the
  randomizable fields batched to one row per world, nominal values), world count and
  ``nconmax``/``njmax``/``contact_maxmatch``; world ``i`` starts from fallen bank state ``i mod len(bank)`` (the env
  draws bank states at random) after one physics step, as the env's reset does. Every control
  step writes new pitch targets with one small torch update outside the graph -- previous target
  + U(-3, 3) rad/s x 0.05 s, clipped to the actuator ctrlrange, left and right alike, as the
  env's random actions do through ``semantics.next_ctrl`` -- then replays one CUDA graph that
  zeroes ``qacc_warmstart`` and runs 25 ``mujoco_warp.step`` calls (stream handshakes as in the
  backend). Not in raw: the ctrl ramp, sensor taps, stability and overflow checks, resets of
  ended worlds and the task layer's torch ops; that is what ``overhead = raw / env - 1`` measures.
  Raw computes every sensor on every substep, as a plain ``mujoco_warp.step`` does; the backend
  skips the sensor stages on the substeps no tap reads (22 of 25), so the overhead can be negative.
* **backend physics**: control steps/s of the env loop counting only the time inside
  ``backend.step`` and ``backend.advance`` (GPU time between CUDA events around each call, in a
  second pass after the timed one; wall time on Warp's CPU device).
* **CPU backend**: the task loop on the CPU MuJoCo backend with this machine's cores.

Prints a markdown table and writes JSON. ``--profile PATH`` writes a ``torch.profiler`` table of
10 env steps of the first robot at the largest world count.

    python benchmarks/warp_throughput.py --uhg-dir PATH --out results.json
    python benchmarks/warp_throughput.py --robots bez1 --worlds 8192 --profile prof.txt
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import platform
import sys
import time
import traceback
import warnings

import numpy as np

ACTION_LIMIT = 3.0  # rad/s, random actions of the env loop and the raw reference
CONTROL_DT = 0.05  # s, semantics.V0.control_dt
PROFILE_STEPS = 10


def _sync(torch, device: str) -> None:
    if str(device).startswith("cuda"):
        torch.cuda.synchronize(device)


def _device_bytes_in_use(device: str) -> int | None:
    """Bytes held by Warp's memory pool and torch's allocator on a CUDA device (None elsewhere)."""
    import torch
    import warp as wp

    if not device.startswith("cuda") or not wp.is_mempool_enabled(device):
        return None
    return int(wp.get_mempool_used_mem_current(device)) + torch.cuda.memory_allocated(device)


def _release_device_memory(device: str) -> None:
    """Free what the last arm left (graphs, model and data arrays) before the next allocates its own."""
    import torch

    gc.collect()  # backend and core hold reference cycles; their arrays go with them
    if device.startswith("cuda"):
        torch.cuda.synchronize(device)
        torch.cuda.empty_cache()


def _robot(name: str, uhg_dir: str | None):
    from getup_bench.robots import builtin, load

    if name.startswith("uhg:"):
        if uhg_dir is None:
            raise SystemExit(f"{name} needs --uhg-dir (folder with the upstream scene_*.xml and meshes)")
        return load(name, assets_dir=uhg_dir)
    return builtin(name)


class _Instrument:
    """Wrap a backend's ``step``/``advance`` (instance attributes) to time or label them."""

    def __init__(self, backend, mode: str):
        import torch

        self.be, self.mode, self.torch = backend, mode, torch
        self.cuda = str(backend.device).startswith("cuda")
        self.wall = 0.0
        self.events: list = []

    def __enter__(self):
        for name in ("step", "advance"):
            setattr(self.be, name, self._wrap(name, getattr(self.be, name)))
        return self

    def __exit__(self, *exc):
        del self.be.step, self.be.advance  # back to the class methods

    def _wrap(self, name: str, fn):
        torch = self.torch

        def timed(*args, **kwargs):
            if self.mode == "label":
                with torch.profiler.record_function(f"backend.{name}"):
                    return fn(*args, **kwargs)
            if not self.cuda:
                t = time.perf_counter()
                out = fn(*args, **kwargs)
                self.wall += time.perf_counter() - t
                return out
            stream = torch.cuda.current_stream(self.be.device)
            start, end = torch.cuda.Event(enable_timing=True), torch.cuda.Event(enable_timing=True)
            start.record(stream)
            out = fn(*args, **kwargs)
            end.record(stream)
            self.events.append((start, end))
            return out

        return timed

    def seconds(self) -> float:
        """Time inside the wrapped calls (call after a device sync)."""
        return self.wall + sum(s.elapsed_time(e) for s, e in self.events) / 1e3


def bench_env(
    robot, bank, backend: str, nworld: int, steps: int, warmup: int, device=None, physics=False, profile=None
) -> dict:
    """Task-loop control steps/s (step + reset of finished worlds) on ``backend``.

    ``physics``: also time the calls into the backend in a second pass (``physics_steps_per_s``).
    ``profile``: a path; write a ``torch.profiler`` table of 10 more steps there.
    """
    import torch

    from getup_bench.backends import make_backend
    from getup_bench.tasks.core import GetUpCore
    from getup_bench.tasks.spec import NO_RANDOMIZATION

    in_use = _device_bytes_in_use(str(device)) if backend == "warp" and device else None
    be = make_backend(backend, [robot], nworld, device=device)
    dev = str(be.device)
    core = GetUpCore(be, [bank], NO_RANDOMIZATION, seed=0)
    xp = core.xp
    core.reset(np.arange(nworld))
    gen = np.random.default_rng(0)
    lim = ACTION_LIMIT
    if backend == "warp":
        acts = [torch.rand((nworld, 5), device=dev, dtype=torch.float64) * 2 * lim - lim for _ in range(8)]
    else:
        acts = [gen.uniform(-lim, lim, (nworld, 5)) for _ in range(8)]

    def one(i: int) -> int:
        res = core.step(acts[i % len(acts)])
        done = xp.nonzero(res.terminated | res.truncated)[0]
        if int(done.shape[0]):
            core.reset(done)
        return int(done.shape[0])

    def timed(n: int, first: int) -> tuple[float, int]:
        _sync(torch, dev)
        t0, resets = time.perf_counter(), 0
        for i in range(first, first + n):
            resets += one(i)
        _sync(torch, dev)
        return time.perf_counter() - t0, resets

    for i in range(warmup):
        one(i)
    dt, resets = timed(steps, warmup)
    out = {"steps_per_s": nworld * steps / dt, "seconds": dt, "resets_per_step": resets / steps}
    if physics:
        with _Instrument(be, "time") as ins:
            dt2, _ = timed(steps, warmup + steps)
        out["physics_steps_per_s"] = nworld * steps / ins.seconds()
        out["physics_fraction"] = ins.seconds() / dt2  # share of the (second pass's) loop time
    if profile:
        _profile(be, one, profile, warmup + 2 * steps)
    if in_use is not None:  # model, data, captured graph and task tensors, after the timed steps
        out["device_mem_gib"] = (_device_bytes_in_use(dev) - in_use) / 2**30
    be.close()  # the warp backend checks the last call's overflow flags here
    return out


def _profile(be, one, path: str, first: int) -> None:
    """Run ``PROFILE_STEPS`` env steps under ``torch.profiler`` and write the op table to ``path``."""
    import torch
    from torch.autograd.profiler_util import FunctionEventAvg
    from torch.profiler import ProfilerActivity

    dev = str(be.device)
    cuda = dev.startswith("cuda")
    activities = [ProfilerActivity.CPU] + ([ProfilerActivity.CUDA] if cuda else [])
    with _Instrument(be, "label"), torch.profiler.profile(activities=activities) as prof:
        for i in range(first, first + PROFILE_STEPS):
            one(i)
        _sync(torch, dev)
    # self_cuda_time_total is the deprecated name of self_device_time_total (torch >= 2.4).
    key = (
        "self_device_time_total"
        if hasattr(FunctionEventAvg, "self_device_time_total")
        else "self_cuda_time_total"
    )
    table = prof.key_averages().table(sort_by=key if cuda else "self_cpu_time_total", row_limit=40)
    with open(path, "w") as f:
        f.write(f"{PROFILE_STEPS} env steps, {be.num_envs} worlds of {be.robots[0].name} on {dev}\n")
        f.write(table)


def bench_raw(robot, bank, nworld: int, steps: int, warmup: int, sizes, substeps: int, device=None) -> dict:
    """Raw ``mujoco_warp.step`` throughput with the env's physics work, in control steps/s.

    See the module docstring for what "raw" includes.
    """
    import mujoco_warp as mjw
    import torch
    import warp as wp

    from getup_bench.backends.base import RANDOMIZABLE_FIELDS

    wdev = wp.get_device(device)
    tdev = torch.device(str(wdev))
    with wp.ScopedDevice(wdev):
        m = mjw.put_model(robot.model, batch_sizes={f: nworld for f in RANDOMIZABLE_FIELDS})
        m.opt.warn_overflow = 0
        m.opt.contact_sensor_maxmatch = sizes.contact_maxmatch
        d = mjw.make_data(robot.model, nworld=nworld, nconmax=sizes.nconmax, njmax=sizes.njmax)
    idx = np.arange(nworld) % len(bank)
    qpos, ctrl = wp.to_torch(d.qpos), wp.to_torch(d.ctrl)
    qpos[:] = torch.as_tensor(bank.qpos[idx], dtype=torch.float32, device=tdev)
    ctrl[:] = torch.as_tensor(bank.ctrl[idx], dtype=torch.float32, device=tdev)
    left = robot.pitch_actuators[0]
    cols = torch.as_tensor(robot.pitch_actuators.reshape(-1), dtype=torch.int64, device=tdev)  # left, right
    lo, hi = (torch.as_tensor(robot.pitch_ctrlrange[:, i], dtype=torch.float32, device=tdev) for i in (0, 1))
    target = ctrl[:, left].clone()
    _sync(torch, str(tdev))  # the writes above ran on torch's stream, Warp's runs on its own
    gen = torch.Generator(device=tdev)
    gen.manual_seed(0)
    lim = ACTION_LIMIT
    dq = [
        (torch.rand((nworld, 5), generator=gen, device=tdev) * 2 * lim - lim) * CONTROL_DT for _ in range(8)
    ]

    def body():
        d.qacc_warmstart.zero_()
        for _ in range(substeps):
            mjw.step(m, d)

    with wp.ScopedDevice(wdev):
        mjw.step(m, d)  # the env's reset takes one physics step after writing the state
        stream = graph = None
        if wdev.is_cuda:
            stream = wdev.stream
            body()  # compile and load every kernel before capturing
            with wp.ScopedCapture(device=wdev, force_module_load=False) as cap:
                body()
            graph = cap.graph

    def run(i: int) -> None:
        torch.clamp(target + dq[i % len(dq)], lo, hi, out=target)
        ctrl[:, cols] = target.repeat(1, 2)
        if graph is None:
            with wp.ScopedDevice(wdev):
                body()
            return
        torch_stream = torch.cuda.current_stream(tdev)
        stream.wait_stream(wp.stream_from_torch(torch_stream))
        wp.capture_launch(graph, stream=stream)
        torch_stream.wait_stream(wp.stream_to_torch(stream))

    for i in range(warmup):
        run(i)
    _sync(torch, str(tdev))
    t0 = time.perf_counter()
    for i in range(warmup, warmup + steps):
        run(i)
    _sync(torch, str(tdev))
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
    p.add_argument(
        "--profile",
        default=None,
        metavar="PATH",
        help="torch.profiler table of 10 env steps (first robot, most worlds)",
    )
    args = p.parse_args(argv)

    import torch
    import warp as wp

    from getup_bench.backends.warp import buffer_sizes, resolve_device
    from getup_bench.tasks.banks import generate_bank

    warnings.simplefilter("ignore")
    device = resolve_device(args.device)
    robots = list(
        dict.fromkeys(list(args.robots) + (["uhg:wolfgang", "uhg:sigmaban"] if args.uhg_dir else []))
    )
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

    profile_at = (robots[0], max(args.worlds)) if args.profile and robots and args.worlds else None
    for name in robots:
        if time.perf_counter() - start > args.budget_s:
            print(f"budget spent, skipping {name}", flush=True)
            continue
        robot = _robot(name, args.uhg_dir)
        bank = generate_bank(robot, args.bank_size, 0)
        sizes = buffer_sizes(robot)
        cpu = None
        if args.cpu_envs:
            cpu = bench_env(robot, bank, "mujoco", args.cpu_envs, args.cpu_steps, 1)
        for nw in args.worlds:
            t = time.perf_counter()
            env = None
            try:
                prof = args.profile if profile_at == (name, nw) else None
                env = bench_env(robot, bank, "warp", nw, args.steps, args.warmup, device, True, prof)
                _release_device_memory(device)
                raw = bench_raw(robot, bank, nw, args.steps, args.warmup, sizes, 25, device)
            except Exception as exc:  # record and go on: one failing model must not end the run
                traceback.print_exc()
                arm = "env" if env is None else "raw"
                rows.append({"robot": name, "worlds": nw, "error": f"{arm}: {exc!r}", "env": env, **sizes._asdict()})
                dump()
                continue
            finally:
                _release_device_memory(device)
            row = {
                "robot": name,
                "worlds": nw,
                "env_steps_per_s": env["steps_per_s"],
                "raw_steps_per_s": raw["steps_per_s"],
                "physics_steps_per_s": env["physics_steps_per_s"],
                "physics_fraction": env["physics_fraction"],
                "env_overhead": raw["steps_per_s"] / env["steps_per_s"] - 1.0,
                "resets_per_step": env["resets_per_step"],
                "env_device_mem_gib": env.get("device_mem_gib"),
                "cpu_steps_per_s": cpu["steps_per_s"] if cpu else None,
                "cpu_envs": args.cpu_envs,
                "warp_over_cpu": env["steps_per_s"] / cpu["steps_per_s"] if cpu else None,
                **sizes._asdict(),
                "raw_overflow": raw["overflow"],
                "wall_s": time.perf_counter() - t,
            }
            rows.append(row)
            dump()
            print(
                f"{name:>13} {nw:>6} env {row['env_steps_per_s']:>10.0f}/s raw {row['raw_steps_per_s']:>10.0f}/s "
                f"physics {row['physics_steps_per_s']:>10.0f}/s overhead {100 * row['env_overhead']:5.1f}% "
                f"cpu {row['cpu_steps_per_s'] or 0:>8.0f}/s ({row['wall_s']:.0f}s)",
                flush=True,
            )
    print(
        f"\n{meta['card']} ({device}), {meta['cpu_cores']} CPU cores, control steps/s (25 physics steps each)"
    )
    print(
        f"| robot | worlds | env | raw mujoco_warp | backend physics (in env) | env overhead (raw/env-1) "
        f"| CPU backend ({args.cpu_envs} envs) | env / CPU | env GPU memory |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    gib = lambda x: f"{x:.1f} GiB" if x is not None else "-"  # noqa: E731
    for r in rows:
        if "error" in r:
            env = r.get("env") or {}
            env_s = f"{env['steps_per_s']:.0f}" if env else "-"
            print(
                f"| {r['robot']} | {r['worlds']} | {env_s} | error: {r['error'][:70]} | | | | | "
                f"{gib(env.get('device_mem_gib'))} |"
            )
            continue
        cpu_s = f"{r['cpu_steps_per_s']:.0f}" if r["cpu_steps_per_s"] else "-"
        ratio = f"{r['warp_over_cpu']:.2f}x" if r["warp_over_cpu"] else "-"
        print(
            f"| {r['robot']} | {r['worlds']} | {r['env_steps_per_s']:.0f} | {r['raw_steps_per_s']:.0f} | "
            f"{r['physics_steps_per_s']:.0f} | {100 * r['env_overhead']:.1f}% | {cpu_s} | {ratio} | "
            f"{gib(r['env_device_mem_gib'])} |"
        )
    if args.profile and profile_at:
        print(f"profile of {profile_at[0]} at {profile_at[1]} worlds: {args.profile}")
    dump()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
