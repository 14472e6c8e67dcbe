"""Benchmark runs: train an agent for several seeds, evaluate each seed, write one result JSON.

Layout (results, policies, checkpoints and records are written atomically; logs are appended)::

    OUT/<task>/<agent>-<preset>/
        run.json              settings of the run (a restart with other settings is refused)
        result.json           the result (getup_bench.results schema), rewritten after every seed
        seed-<k>/             checkpoints, tensorboard logs, policy.<ext>, policy.onnx,
                              train.json (steps, wall time), eval.json (per-robot evaluation)

A seed is finished when its ``eval.json`` exists; a restarted run skips finished seeds, reuses a
trained ``policy.*`` that was not yet evaluated, and resumes training from the latest checkpoint.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any

from getup_bench._io import atomic_write_json
from getup_bench.agents.base import Agent, AgentError, Policy, get_agent
from getup_bench.eval.evaluate import evaluate_policy
from getup_bench.results import add_seed, bank_hashes, finalize, new_result, write_result
from getup_bench.tasks.registry import get_spec
from getup_bench.tasks.spec import TaskSpec

EVAL_EPISODES = 100  # per robot: the whole v0 evaluation bank


class RunError(ValueError):
    """Bad run settings (seeds syntax, a conflicting earlier run in the output folder)."""


def parse_seeds(text: str) -> tuple[int, ...]:
    """``"0-9"``, ``"0,3,5"`` or a mix (``"0-2,7"``) -> sorted unique seeds."""
    seeds: set[int] = set()
    for part in text.split(","):
        part = part.strip()
        m = re.fullmatch(r"(\d+)(?:-(\d+))?", part)
        if not m:
            raise RunError(f"bad --seeds {text!r}: use a range like 0-9, a list like 0,3,5, or both (0-2,7)")
        lo, hi = int(m.group(1)), int(m.group(2) or m.group(1))
        if hi < lo:
            raise RunError(f"bad --seeds range {part!r}: the end is below the start")
        seeds.update(range(lo, hi + 1))
    return tuple(sorted(seeds))


@dataclass(frozen=True)
class RunConfig:
    """One ``getup-bench run``. ``eval_episodes`` and ``train_bank_size`` exist for quick tests."""

    agent: str
    task: str
    preset: str | None = None
    seeds: tuple[int, ...] = (0,)
    steps: int | None = None
    num_envs: int | None = None
    backend: str | None = None
    device: str | None = None
    out: Path = Path("runs")
    video: Path | None = None
    progress: bool = True
    eval_episodes: int | None = None
    train_bank_size: int | None = None
    overrides: tuple[str, ...] = ()  # "KEY=VALUE" hyperparameter changes (--set)
    extend: bool = False  # raise --steps of an existing run: finished seeds train on (--extend)
    notes: tuple[str, ...] = field(default=(), compare=False)


def run_dir(out: str | Path, task: str, agent: str, preset: str) -> Path:
    return Path(out) / task / f"{agent}-{preset}"


def _versions() -> dict[str, str]:
    out = {}
    for key, dist in [("sb3_contrib", "sb3-contrib"), ("rsl_rl", "rsl-rl-lib"), ("tensordict", "tensordict")]:
        with contextlib.suppress(metadata.PackageNotFoundError):
            out[key] = metadata.version(dist)
    return out


def _settings(cfg: RunConfig, agent: Agent, preset: str, spec: TaskSpec, steps: int, backend: str) -> dict:
    return {
        "agent": agent.name,
        "preset": agent.preset_label(preset),
        "task": spec.id,
        "spec_hash": spec.hash,
        "steps": steps,
        "backend": backend,
        "device": agent.resolve_device(preset, backend, cfg.device),
        "hyperparameters": agent.hyperparameters(preset, cfg.num_envs),
        "eval_episodes": cfg.eval_episodes or EVAL_EPISODES,
        "train_bank_size": cfg.train_bank_size,
    }


def _check_settings(root: Path, settings: dict, extend: bool = False) -> None:
    """Refuse to mix seeds trained with other settings into one result.

    With ``extend``, a larger ``steps`` is the one change allowed: run.json is updated (seeds
    evaluated below the budget are trained on, see :func:`_reopen_seed`; one process per seed
    may extend the same run).
    """
    path = root / "run.json"
    if not path.exists():
        atomic_write_json(path, settings)
        return
    before = json.loads(path.read_text())
    # hyperparameters are compared as JSON (tuples become lists)
    now = json.loads(json.dumps(settings))
    diff = sorted(k for k in set(before) | set(now) if before.get(k) != now.get(k))
    if extend:
        if others := [k for k in diff if k != "steps"]:
            raise RunError(f"--extend only raises --steps of the run in {root}; {', '.join(others)} differ")
        if now["steps"] < before["steps"]:
            raise RunError(f"--extend needs at least the --steps of the run in {root} ({before['steps']})")
        if diff:
            atomic_write_json(path, settings)
        return
    if diff:
        hint = " or add --extend to train its seeds further" if diff == ["steps"] else ""
        raise RunError(
            f"{root} holds a run with other settings ({', '.join(diff)} differ); "
            f"use another --out, remove that folder{hint}"
        )


def _reopen_seed(sd: Path, steps: int) -> int | None:
    """Move a seed's evaluation and final policy, trained for fewer than ``steps``, to
    ``sd/at-<n>-steps/`` (kept, not deleted) so that training resumes from its checkpoint."""
    ev = json.loads((sd / "eval.json").read_text())
    done = int(ev["env_steps"])
    if done >= steps:
        return None
    keep = sd / f"at-{done}-steps"
    keep.mkdir(exist_ok=True)
    for f in ["eval.json", "train.json", *(p.name for p in sd.glob("policy.*"))]:
        if (sd / f).exists():
            os.replace(sd / f, keep / f)
    return done


def train_seed(
    agent: Agent, cfg: RunConfig, spec: TaskSpec, preset: str, steps: int, backend: str, seed: int, sd: Path
) -> tuple[Policy, dict]:
    """The trained policy of one seed (reused when already saved) and its train.json record."""
    policy_file = sd / f"policy{agent.policy_class.suffix}"
    train_file = sd / "train.json"
    if policy_file.exists():  # trained earlier, killed before its evaluation finished
        policy = agent.policy_class.load(policy_file)
        if train_file.exists():
            return policy, json.loads(train_file.read_text())
        record = {
            "env_steps": policy.env_steps if policy.env_steps is not None else steps,
            "train_wall_time_s": None,
        }
        atomic_write_json(train_file, record)
        return policy, record
    t0 = time.time()
    policy = agent.train(
        spec,
        steps,
        seed,
        sd,
        backend=backend,
        device=cfg.device,
        num_envs=cfg.num_envs,
        preset=preset,
        progress=cfg.progress,
        resume=True,
        train_bank_size=cfg.train_bank_size,
    )
    policy.save(policy_file)
    with contextlib.suppress(AgentError):  # e.g. the random baseline has no ONNX form
        policy.export_onnx(sd / "policy.onnx")
    record = {
        "env_steps": policy.env_steps if policy.env_steps is not None else steps,
        "train_wall_time_s": time.time() - t0,
    }
    atomic_write_json(train_file, record)
    return policy, record


def evaluate_seed(policy: Policy, spec: TaskSpec, seed: int, train: dict, episodes: int | None) -> dict:
    t0 = time.time()
    per_robot = evaluate_policy(policy, spec, episodes=episodes)
    eval_wall = time.time() - t0
    train_wall = train["train_wall_time_s"]  # None when the training record was lost
    return {
        "seed": seed,
        "env_steps": int(train["env_steps"]),
        "train_wall_time_s": train_wall,
        "eval_wall_time_s": eval_wall,
        "wall_time_s": None if train_wall is None else float(train_wall) + eval_wall,
        "per_robot": per_robot,
    }


def build_result(
    spec: TaskSpec,
    agent: Agent,
    preset: str | None,
    hyperparameters: dict[str, Any],
    backend: str,
    device: str | None,
    evals: Sequence[dict],
    root: Path | None = None,
    extra: dict[str, Any] | None = None,
    notes: Sequence[str] = (),
) -> dict:
    """A validated result from per-seed ``eval.json`` records."""
    res = new_result(
        spec,
        agent=agent.name,
        preset=preset,
        hyperparameters=hyperparameters,
        backend=backend,
        device=device,
        banks=evaluated_banks(spec, evals, root),
        notes=list(notes) or None,
        extra=extra,
    )
    res["versions"].update(_versions())
    for ev in evals:
        policy_path = None
        if root is not None:
            found = sorted((root / f"seed-{ev['seed']}").glob("policy.*"))
            policy_path = str(found[0].relative_to(root)) if found else None
        add_seed(
            res,
            ev["seed"],
            ev["per_robot"],
            env_steps=ev["env_steps"],
            wall_time_s=ev["wall_time_s"],
            policy_path=policy_path,
        )
    return finalize(res)


def evaluated_banks(spec: TaskSpec, evals: Sequence[dict], root: Path | None = None) -> dict[str, str]:
    """The evaluation bank of each robot, as the seeds' ``eval.json`` records name it.

    Seeds evaluated on different banks (e.g. a generator change between sessions) cannot share a
    result; records from before bank hashes were kept are taken to use the current bank.
    """
    current: dict[str, str] = {}
    banks: dict[str, str] = {}
    for robot in spec.eval_robots:
        seen: dict[str, list] = {}
        for ev in evals:
            row = ev["per_robot"].get(robot)
            if row is None:
                continue
            if not row.get("bank_hash") and not current:
                current = bank_hashes(spec)
            seen.setdefault(row.get("bank_hash") or current[robot], []).append(ev["seed"])
        if len(seen) > 1:
            where = "; ".join(f"bank {h}: seeds {', '.join(map(str, sd))}" for h, sd in seen.items())
            now = (current or bank_hashes(spec))[robot]
            folder = root if root is not None else "the run folder"
            raise RunError(
                f"{robot}: the seeds were evaluated on different banks ({where}; the current bank "
                f"is {now}). Delete seed-<k>/eval.json in {folder} for the seeds on another bank: "
                "the next run evaluates their saved policies again on the current bank"
            )
        if seen:
            banks[robot] = next(iter(seen))
        else:
            banks[robot] = (current or bank_hashes(spec))[robot]
    return banks


def _check_finished_banks(spec: TaskSpec, root: Path, seeds: Sequence[int]) -> None:
    """Refuse before training when finished seeds used another bank than new seeds would."""
    finished = [json.loads(f.read_text()) for k in seeds if (f := root / f"seed-{k}" / "eval.json").exists()]
    if finished and len(finished) < len(seeds):
        rows = {r: {"bank_hash": h} for r, h in bank_hashes(spec).items()}
        evaluated_banks(spec, [*finished, {"seed": "<new seeds>", "per_robot": rows}], root)


def run(cfg: RunConfig, log=print) -> dict:
    """Train and evaluate every seed of ``cfg`` (skipping finished ones); returns the result."""
    agent = get_agent(cfg.agent)
    preset = cfg.preset or agent.default_preset
    agent.preset(preset)  # unknown preset -> AgentError
    agent.set_overrides(cfg.overrides)
    if not agent.trainable and agent.name == "onnx":
        raise AgentError("the onnx agent does not train; use `getup-bench eval --policy FILE.onnx --task ID`")
    spec = get_spec(cfg.task)
    backend = agent.resolve_backend(preset, cfg.backend)
    steps = cfg.steps if cfg.steps is not None else agent.default_steps(preset)
    if steps < 0:
        raise RunError(f"--steps must be >= 0, got {steps}")
    if not cfg.seeds:
        raise RunError("no seeds to run")
    settings = _settings(cfg, agent, preset, spec, steps, backend)
    root = run_dir(cfg.out, spec.id, agent.name, settings["preset"])
    root.mkdir(parents=True, exist_ok=True)
    _check_settings(root, settings, cfg.extend)
    if not cfg.extend:
        _check_finished_banks(spec, root, cfg.seeds)
    started = time.time()
    evals: list[dict] = []
    first_policy: Policy | None = None
    for seed in cfg.seeds:
        sd = root / f"seed-{seed}"
        eval_file = sd / "eval.json"
        if eval_file.exists() and cfg.extend and (done := _reopen_seed(sd, steps)) is not None:
            log(f"seed {seed}: extending from {done} to {steps} steps (earlier evaluation kept)")
        if eval_file.exists():
            log(f"seed {seed}: finished earlier ({eval_file}), skipping")
            evals.append(json.loads(eval_file.read_text()))
            continue
        sd.mkdir(parents=True, exist_ok=True)
        policy, train = train_seed(agent, cfg, spec, preset, steps, backend, seed, sd)
        ev = evaluate_seed(policy, spec, seed, train, cfg.eval_episodes)
        atomic_write_json(eval_file, ev)
        evals.append(ev)
        if first_policy is None:
            first_policy = policy
        rates = ", ".join(f"{r} {v['success_rate']:.0%}" for r, v in ev["per_robot"].items())
        train_s = "?" if ev["train_wall_time_s"] is None else f"{ev['train_wall_time_s']:.0f}"
        log(
            f"seed {seed}: {rates} ({ev['env_steps']} steps, train {train_s} s, eval {ev['eval_wall_time_s']:.0f} s)"
        )
        write_result(root / "result.json", _result(cfg, agent, spec, settings, evals, root, started))
    result = _result(cfg, agent, spec, settings, evals, root, started)
    write_result(root / "result.json", result)
    if cfg.video is not None:
        from getup_bench.agents.video import record_video

        policy = first_policy
        if policy is None:
            policy_file = root / f"seed-{cfg.seeds[0]}" / f"policy{agent.policy_class.suffix}"
            policy = agent.policy_class.load(policy_file)
        log(f"video: {record_video(policy, spec, cfg.video)}")
    return result


def _result(cfg, agent, spec, settings, evals, root, started) -> dict:
    hp = {**settings["hyperparameters"], "steps": settings["steps"]}
    extra = {
        "run_dir": str(root),
        "eval_backend": "mujoco",
        "eval_episodes_per_robot": settings["eval_episodes"],
        "session_wall_time_s": time.time() - started,
        "total_env_steps": int(sum(e["env_steps"] for e in evals)),
    }
    if cfg.train_bank_size:
        extra["train_bank_size"] = cfg.train_bank_size
    if agent.overrides:
        extra["overrides"] = dict(agent.overrides)
    return build_result(
        spec,
        agent,
        settings["preset"],  # the label: PRESET+<hash> with --set
        hp,
        settings["backend"],
        settings["device"],
        evals,
        root,
        extra,
        cfg.notes,
    )


def evaluate_file(
    policy_path: str | Path,
    task: str,
    *,
    action_scale: float = 1.0,
    seed: int = 0,
    episodes: int | None = None,
    video: Path | None = None,
    log=print,
) -> dict:
    """Evaluate an exported ONNX policy on ``task``; returns a validated one-seed result."""
    import hashlib

    from getup_bench.agents.baselines import OnnxPolicy

    spec = get_spec(task)
    policy = OnnxPolicy.load(policy_path, action_scale=action_scale)
    agent = get_agent("onnx")
    t0 = time.time()
    per_robot = evaluate_policy(policy, spec, episodes=episodes)
    ev = {"seed": seed, "env_steps": None, "wall_time_s": time.time() - t0, "per_robot": per_robot}
    hp = {
        "policy_file": Path(policy_path).name,
        "policy_sha256": hashlib.sha256(policy.data).hexdigest(),
        "action_scale": action_scale,
    }
    ran = {row["episodes"] for row in per_robot.values()}
    extra = {"eval_backend": "mujoco", "eval_episodes_per_robot": ran.pop() if len(ran) == 1 else sorted(ran)}
    notes = [f"evaluation of an exported policy file; seed {seed} is the label given with --seed"]
    result = build_result(spec, agent, None, hp, "mujoco", "cpu", [ev], None, extra, notes)
    if video is not None:
        from getup_bench.agents.video import record_video

        log(f"video: {record_video(policy, spec, video)}")
    return result
