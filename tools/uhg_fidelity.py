"""Measure task v1 (and v0) against the released UHG environment with the released policy.

Needs a runnable copy of the released environment (upstream unified-humanoid-getup at 2d64e11 with
its pinned dependencies) and its policy ``crossq_live.onnx``. For each robot it runs the policy in
the released environment from the first 100 non-standing states of its start-state cache
(``tests/uhg_driver.py``), then in getup-bench from the same states (v0 and v1, official models),
on v1's own evaluation banks (official models) and on the built-in replicas, and prints the
success table of docs/task-v1.md (and writes it as JSON with ``--json``).

    .venv/bin/python tools/uhg_fidelity.py --run RUN_DIR --python UHG_PY --policy crossq_live.onnx \
        [--robots bez1,wolfgang] [--episodes 100] [--json docs/data/uhg_fidelity.json]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from getup_bench.agents.baselines import OnnxPolicy
from getup_bench.backends.mujoco_cpu import MujocoCPUBackend
from getup_bench.eval.evaluate import evaluate_policy, run_episodes
from getup_bench.robots import load
from getup_bench.tasks import semantics as sem
from getup_bench.tasks.banks import Bank
from getup_bench.tasks.core import GetUpCore
from getup_bench.tasks.envs import task_banks
from getup_bench.tasks.registry import ROBOT_TOKENS, ROBOTS, get_spec
from getup_bench.tasks.spec import NO_RANDOMIZATION

TESTS = Path(__file__).resolve().parents[1] / "tests"
DRIVER = TESTS / "uhg_driver.py"


def step_deviations(robot, rec: dict) -> dict:
    """Per-step |v1 - released| of q, q̇ and gyro, v1 re-synchronized to every recorded step (the
    replay of tests/test_uhg_parity.py): 99th percentile over all steps and the largest 95th
    percentile of any 4 consecutive episodes (the bounds that test states)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("uhg_parity", TESTS / "test_uhg_parity.py")
    parity = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(parity)
    _, res = parity.replay_steps(robot, rec)
    err = np.abs(res.obs - rec["obs"])
    groups = {"q": slice(0, 5), "qdot": slice(5, 10), "gyro": slice(18, 21)}
    blocks = rec["episode"] // 4
    out = {}
    for name, cols in groups.items():
        out[f"{name}_p99"] = float(np.quantile(err[:, cols], 0.99))
        out[f"{name}_block4_p95_max"] = max(float(np.quantile(err[blocks == b][:, cols], 0.95)) for b in np.unique(blocks))
    return out


def released_episodes(args, robot: str, out: Path) -> dict:
    cmd = [args.python, str(DRIVER), args.run, robot, str(out), "--policy", args.policy]
    subprocess.run(cmd + ["--count", str(args.episodes)], check=True, capture_output=True, cwd=out.parent)
    return dict(np.load(out))


def success_from(robot, bank: Bank, policy, semantics: sem.Semantics) -> np.ndarray:
    n = len(bank)
    core = GetUpCore(MujocoCPUBackend([robot], n), [bank], NO_RANDOMIZATION, seed=0, semantics=semantics)
    try:
        return run_episodes(core, policy, np.arange(n))["success"]
    finally:
        core.close()


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--run", required=True, help="the released environment's work tree")
    p.add_argument("--python", required=True, help="its interpreter (numpy 1.26, MuJoCo 3.2.2)")
    p.add_argument("--policy", required=True, help="crossq_live.onnx")
    p.add_argument("--robots", default=",".join(ROBOTS))
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--json", help="write the table as JSON here")
    args = p.parse_args()
    policy = OnnxPolicy(Path(args.policy).read_bytes(), action_scale=2 * np.pi)
    model_dir = Path(args.run) / "unified_humanoid_get_up_env" / "mujoco_simulator" / "model"
    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.robots.split(","):
            rec = released_episodes(args, name, Path(tmp) / f"{name}.npz")
            last = np.r_[np.flatnonzero(np.diff(rec["episode"])), len(rec["episode"]) - 1]
            robot = load(f"uhg:{name}", assets_dir=model_dir)
            cache = Bank(name, robot.model_hash, "imported", 0, "released-cache", rec["reset_qpos"], rec["reset_ctrl"])
            spec = get_spec(f"GetUp-{ROBOT_TOKENS[name]}-v1")
            eval_bank = task_banks(spec, [robot], "eval", progress=True)[0]
            builtin = evaluate_policy(policy, spec)[name]
            builtin_v0 = evaluate_policy(policy, get_spec(f"GetUp-{ROBOT_TOKENS[name]}-v0"))[name]
            rows[name] = {
                "released_env": float(rec["stand"][last].mean()),
                "v0_official_released_states": float(success_from(robot, cache, policy, sem.V0).mean()),
                "v1_official_released_states": float(success_from(robot, cache, policy, sem.V1).mean()),
                "v0_official_eval_bank": float(success_from(robot, eval_bank, policy, sem.V0).mean()),
                "v1_official_eval_bank": float(success_from(robot, eval_bank, policy, sem.V1).mean()),
                "v0_builtin_eval_bank": builtin_v0["success_rate"],
                "v1_builtin_eval_bank": builtin["success_rate"],
                "episodes": int(len(last)),
                "step_deviation": step_deviations(robot, rec),
            }
            print(name, rows[name], flush=True)
    cols = [k for k in next(iter(rows.values())) if k not in ("episodes", "step_deviation")]
    print("| robot | " + " | ".join(cols) + " |")
    print("|---|" + "---:|" * len(cols))
    for name, row in rows.items():
        print(f"| {name} | " + " | ".join(f"{100 * row[c]:.0f} %" for c in cols) + " |")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(rows, indent=2) + "\n")


if __name__ == "__main__":
    main()
