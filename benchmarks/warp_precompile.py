"""Precompile a task's MuJoCo-Warp CUDA kernels on any machine (no GPU needed) into a kernel cache.

A fresh GPU machine compiles MuJoCo-Warp's kernels before a run's first step: set-up took about
150 s with a cold kernel cache and 8 s with a warm one (PPO runs of 2026-12-13, docs/results.md),
a quarter of a 10-minute leased call. This script runs
the task's batched training env on Warp's CPU device for a little over one episode (so every
reset, step and autoreset kernel is launched), records each launched kernel module with the block
size a CUDA launch of it would use, and compiles those modules for a CUDA architecture with Warp's
bundled NVRTC into a Warp kernel cache:

    python benchmarks/warp_precompile.py GetUp-Wolfgang-v0 --arch 90 --cache warpcache   # H100/H200
    WARP_CACHE_PATH=warpcache getup-bench run --agent ppo --preset gpu ...               # GPU machine

Warp loads a cached module only where the module's content hash (kernel source, options, block
size, Warp version) matches, so a cache from another version or model costs nothing but the
compile it fails to save, and modules only CUDA launches (MuJoCo-Warp has a few CUDA-only
branches) are compiled on the GPU as usual. The GPU machine must run the same Warp, MuJoCo and
MuJoCo-Warp versions and the same robot models. It writes cubins, which Warp loads where the
driver is older than Warp's CUDA toolkit (driver 580 = CUDA 13.0 against Warp 1.19's 13.4 on the
device machines); with a newer driver Warp looks for PTX instead and compiles as before.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import warp as wp

# A CUDA launch with no block size runs 256 threads per block (Warp's default).
CUDA_DEFAULT_BLOCK_DIM = 256


def record_launches(run) -> dict[int, tuple[object, set[int]]]:
    """Call ``run()`` with Warp's module-loading calls wrapped; the modules they loaded.

    Returns ``{id(module): (module, {block_dim, ...})}`` with CUDA's block sizes (the CPU device
    runs every kernel with one thread per block). ``get_suggested_block_size`` loads a kernel's
    default (256-thread) variant, which MuJoCo-Warp asks for before launching some kernels with
    other block sizes; a launch over an empty grid loads nothing.
    """
    launched: dict[int, tuple[object, set[int]]] = {}
    originals = {
        "launch": wp.launch,
        "launch_tiled": wp.launch_tiled,
        "get_suggested_block_size": wp.get_suggested_block_size,
    }

    def recording(name):
        original = originals[name]

        def launch(kernel, *args, **kwargs):
            dim = kwargs.get("dim", args[0] if args else 1)
            if name == "get_suggested_block_size" or np.prod(dim) > 0:
                block_dim = kwargs.get("block_dim")
                launched.setdefault(id(kernel.module), (kernel.module, set()))[1].add(
                    block_dim if block_dim and block_dim > 0 else CUDA_DEFAULT_BLOCK_DIM
                )
            return original(kernel, *args, **kwargs)

        return launch

    try:
        for name in originals:
            setattr(wp, name, recording(name))
        run()
    finally:
        for name, original in originals.items():
            setattr(wp, name, original)
    return launched


def exercise_task(task: str, num_envs: int, steps: int, seed: int = 0) -> None:
    """Reset the task's training env on Warp's CPU device and step it with random actions."""
    from getup_bench.robots.robot import PITCH_DOFS
    from getup_bench.tasks.envs import make_core

    _, core = make_core(task, num_envs, backend="warp", device="cpu", seed=seed)
    rng = np.random.default_rng(seed)
    core.reset(np.arange(num_envs))
    vmax = core.sem.vmax
    for _ in range(steps):
        res = core.step(rng.uniform(-vmax, vmax, (num_envs, len(PITCH_DOFS))))
        done = np.nonzero(np.asarray(res.terminated | res.truncated))[0]
        if len(done):
            core.reset(done)


def compile_modules(launched, cache: Path, arch: int) -> list[Path]:
    """Compile every (module, block size) for ``arch`` into Warp's cache layout under ``cache``."""
    root = cache / wp.config.version  # what Warp uses for WARP_CACHE_PATH=cache
    written = []
    for module, block_dims in launched.values():
        for block_dim in sorted(block_dims):
            # compile_aot_module builds the module's default variant: make it this block size
            module.options["block_dim"] = block_dim
            ident = module.get_module_identifier(block_dim)
            written += wp.compile_aot_module(module, arch=arch, module_dir=root / ident, use_ptx=False)
    return written


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("tasks", nargs="+", help="task ids, e.g. GetUp-Wolfgang-v0")
    ap.add_argument("--arch", type=int, default=90, help="CUDA compute capability x10 (90: H100/H200)")
    ap.add_argument("--cache", type=Path, required=True, help="the folder to set as WARP_CACHE_PATH")
    ap.add_argument("--num-envs", type=int, default=16)
    ap.add_argument("--steps", type=int, default=105, help="env steps (an episode is 100)")
    args = ap.parse_args(argv)
    wp.init()
    for task in args.tasks:
        t0 = time.perf_counter()
        launched = record_launches(lambda t=task: exercise_task(t, args.num_envs, args.steps))
        t1 = time.perf_counter()
        written = compile_modules(launched, args.cache, args.arch)
        variants = sum(len(b) for _, b in launched.values())
        print(
            f"{task}: {len(launched)} modules, {variants} variants launched in {t1 - t0:.0f} s on CPU; "
            f"{len(written)} files for sm_{args.arch} in {time.perf_counter() - t1:.0f} s -> {args.cache}"
        )


if __name__ == "__main__":
    main()
