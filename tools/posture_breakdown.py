"""Success by start posture, and how the failed episodes end, for policies on a task's evaluation banks.

Each LABEL=POLICY is a zoo reference (``zoo:<entry>[:s<seed>]``), an exported ``.onnx`` policy or
an SB3 training checkpoint (``seed-K/checkpoint.zip``, of ``--agent``). Every evaluation state is
classed by its trunk pitch (prone > 30°, supine < -30°, else side or other) and every episode by
how it ends (stood; half up: head 0.4-0.8 H, sitting or kneeling; low: head below 0.4 H;
terminated). Prints a markdown table; ``--out`` keeps the counts as JSON. ``--crouches N`` runs
the policies from N deep-crouch training starts (``banks.crouch_bank``, seed 0) of each evaluation
robot instead: can the policy rise from a crouch? ``--sits N`` does the same from N sitting starts
(``banks.sit_bank``), ``--squats N`` from leaning-back squats (``banks.squat_bank``). ``--lift S``
keeps the training lift on at S of the robot's weight: could the policy rise with that help?

    .venv/bin/python tools/posture_breakdown.py --task GetUp-Sigmaban-v2 s2=zoo:e9fecebd:s2
    .venv/bin/python tools/posture_breakdown.py --task GetUp-Sigmaban-v2 --crouches 200 s2=zoo:e9fecebd:s2
"""

from __future__ import annotations

import argparse
import sys

import torch

from getup_bench._io import atomic_write_json
from getup_bench.agents.base import AgentError, get_agent
from getup_bench.agents.baselines import OnnxPolicy
from getup_bench.eval.evaluate import OUTCOMES, evaluate_policy
from getup_bench.leaderboard import zoo
from getup_bench.leaderboard.store import LeaderboardError
from getup_bench.tasks.banks import CROUCH_GENERATOR, POSTURES, SIT_GENERATOR, SQUAT_GENERATOR, load_or_build
from getup_bench.tasks.envs import task_robots
from getup_bench.tasks.registry import UnknownTaskError, get_spec


def load(ref: str, agent: str):
    """A policy function (obs -> actions) for a zoo reference, an ONNX file or a checkpoint."""
    path = str(zoo.resolve(ref).path) if ref.startswith("zoo:") else ref
    if path.endswith(".onnx"):
        return OnnxPolicy.load(path)
    return get_agent(agent).policy_class.load(path)


def table(rows: dict[str, dict]) -> list[str]:
    fails = [o for o in OUTCOMES if o != "stood"]
    head = ["policy", "robot", *(f"{p} stood" for p in POSTURES), *(f"failed: {o}" for o in fails)]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for label, per_robot in rows.items():
        for robot, r in per_robot.items():
            b = r["breakdown"]
            stood = [f"{b[p]['stood']}/{sum(b[p].values())}" for p in POSTURES]
            failed = [str(sum(b[p][o] for p in POSTURES)) for o in fails]
            lines.append("| " + " | ".join([label, robot, *stood, *failed]) + " |")
    return lines


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", required=True)
    ap.add_argument("--agent", default="crossq", choices=("crossq", "sac", "tqc"), help="of checkpoint.zip files")
    ap.add_argument("--out", help="write the counts here as JSON")
    posed = ap.add_mutually_exclusive_group()
    posed.add_argument("--crouches", type=int, default=0, metavar="N", help="start from N deep crouches instead")
    posed.add_argument("--sits", type=int, default=0, metavar="N", help="start from N sitting poses instead")
    posed.add_argument("--squats", type=int, default=0, metavar="N", help="start from N leaning-back squats instead")
    ap.add_argument("--lift", type=float, default=0.0, metavar="S", help="with the training lift at S of the weight")
    ap.add_argument("policies", nargs="+", metavar="LABEL=POLICY")
    args = ap.parse_args(argv)
    kinds = (("--crouches", args.crouches, CROUCH_GENERATOR), ("--sits", args.sits, SIT_GENERATOR), ("--squats", args.squats, SQUAT_GENERATOR))  # fmt: skip
    for flag, n, _ in kinds:
        if n < 0:
            ap.error(f"{flag} {n}: give a number of posed states >= 1, or 0 for the evaluation banks")
    if not 0.0 <= args.lift <= 1.0:
        ap.error(f"--lift {args.lift}: give a share of the robot's weight in [0, 1]")
    generator, size = next(((g, n) for _, n, g in kinds if n), (SIT_GENERATOR, 0))
    torch.set_num_threads(1)
    try:  # every policy is loaded before the first evaluation, so a bad one fails at once
        spec = get_spec(args.task)
        policies = {label: load(ref or label, args.agent) for label, _, ref in (p.partition("=") for p in args.policies)}
    except (AgentError, LeaderboardError, UnknownTaskError) as exc:
        print(f"posture_breakdown: {exc}", file=sys.stderr)
        return 2
    banks = None
    if size:
        robots = task_robots(spec, "eval")
        banks = [load_or_build(robot, "train", 0, size, generator, progress=False) for robot in robots]
    rows = {
        label: evaluate_policy(policy, spec, by_posture=True, banks=banks, lift_share=args.lift)
        for label, policy in policies.items()
    }
    print("\n".join(table(rows)))
    if args.out:
        starts = f"{generator.split('-')[0]}_bank(seed=0, size={size})" if size else "evaluation banks"
        out = {"task": args.task, "spec_hash": spec.hash, "starts": starts, "lift_share": args.lift, "rows": rows}
        atomic_write_json(args.out, out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
