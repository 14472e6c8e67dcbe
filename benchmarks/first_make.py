"""Time to the first ``gym.make`` of built-in tasks on a fresh install (empty user cache).

Each measurement is a fresh interpreter with its own empty ``GETUP_BENCH_CACHE``, as a new user
has: ``make`` = wall time of ``import gymnasium, getup_bench; gym.make(ID, split=...); reset()``;
the reference measured in the same run is ``import gymnasium, getup_bench`` alone, so ``make - import``
is what opening the task costs. Target: ``make`` < 5 s for every task (the shipped banks are
loaded, nothing is built).

    python benchmarks/first_make.py                               # one task per family
    python benchmarks/first_make.py --tasks GetUp-All-v2 --repeat 3 --json out.json
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

DEFAULT_TASKS = ("GetUp-Sigmaban-v2", "GetUp-LOO-Wolfgang-v2", "GetUp-All-v2", "GetUp-Scale-Wolfgang-k3-v2")
TARGET_S = 5.0


def _timed(code: str) -> float:
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "GETUP_BENCH_CACHE": cache}
        t = time.perf_counter()
        subprocess.run([sys.executable, "-c", code], check=True, env=env, capture_output=True)
        return time.perf_counter() - t


def measure(task: str, split: str, repeat: int) -> dict:
    imp = "import gymnasium as gym, getup_bench"
    make = f"{imp}; e = gym.make({task!r}, split={split!r}); e.reset(seed=0)"
    t_imp = statistics.median(_timed(imp) for _ in range(repeat))
    t_make = statistics.median(_timed(make) for _ in range(repeat))
    return {"task": task, "split": split, "import_s": t_imp, "make_s": t_make, "open_s": t_make - t_imp,
            "ok": t_make < TARGET_S}  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tasks", nargs="+", default=list(DEFAULT_TASKS))
    ap.add_argument("--repeat", type=int, default=3, help="fresh interpreters per measurement (median)")
    ap.add_argument("--json", help="also write the rows to this file")
    args = ap.parse_args(argv)
    rows = [measure(t, split, args.repeat) for t in args.tasks for split in ("train", "eval")]
    print("| task | split | import s | first make + reset s | opening the task s | < 5 s |")
    print("|---|---|---:|---:|---:|---|")
    for r in rows:
        print(f"| {r['task']} | {r['split']} | {r['import_s']:.2f} | {r['make_s']:.2f} | {r['open_s']:.2f} | "
              f"{'yes' if r['ok'] else 'NO'} |")  # fmt: skip
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"rows": rows, "python": sys.version.split()[0]}, f, indent=2)
    return 0 if all(r["ok"] for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
