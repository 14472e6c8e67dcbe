"""Evaluate SB3 training checkpoints (CrossQ, SAC, TQC: ``seed-K/checkpoint.zip``) on a task's evaluation banks.

For recipe searches stopped before their budget: each LABEL=PATH is loaded (its checksum record
checked) and evaluated deterministically on the 100 held-out states per robot; the rows go to
``--out`` as JSON; ``--export DIR`` also writes each policy as ``DIR/LABEL.onnx`` (rad/s out).

    .venv/bin/python tools/eval_checkpoints.py --task GetUp-Sigmaban-v2 --out rows.json \
        A1=runs/GetUp-Sigmaban-v2/crossq-fast+f15abc6d/seed-1/checkpoint.zip ...
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import torch

from getup_bench.agents.base import get_agent
from getup_bench.eval.evaluate import evaluate_policy
from getup_bench.tasks.registry import get_spec


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", required=True)
    ap.add_argument("--agent", default="crossq", choices=("crossq", "sac", "tqc"))
    ap.add_argument("--out", required=True)
    ap.add_argument("--export", metavar="DIR", help="also write each policy as DIR/LABEL.onnx")
    ap.add_argument("checkpoints", nargs="+", metavar="LABEL=PATH")
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    spec = get_spec(args.task)
    policy_class = get_agent(args.agent).policy_class
    rows = {}
    for item in args.checkpoints:
        label, _, path = item.partition("=")
        policy = policy_class.load(path)
        per_robot = evaluate_policy(policy, spec)
        rows[label] = {"checkpoint": path, "env_steps": policy.env_steps, "per_robot": per_robot}
        if args.export:
            rows[label]["onnx"] = str(policy.export_onnx(Path(args.export) / f"{label}.onnx"))
        print(label, policy.env_steps, {r: v["success_rate"] for r, v in per_robot.items()}, flush=True)
    with open(args.out, "w") as f:
        json.dump({"task": args.task, "spec_hash": spec.hash, "rows": rows}, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
