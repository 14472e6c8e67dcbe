"""Benchmark runs: train an agent for several seeds, evaluate each seed, write one result JSON.

Layout (results, policies, checkpoints and records are written atomically; logs are appended)::

    OUT/<task>/<agent>-<preset>/
        run.json              settings of the run (a restart with other settings is refused)
        result.json           the result (getup_bench.results schema), rewritten after every seed
        seed-<k>/             checkpoints, tensorboard logs, policy.<ext>, policy.onnx,
                              train.json (steps, wall time, the commits that trained it),
                              eval.json (per-robot evaluation)

A seed is finished when its ``eval.json`` exists; a restarted run skips finished seeds, reuses a
trained ``policy.*`` that was not yet evaluated, and resumes training from the latest checkpoint.
"""

from __future__ import annotations

import contextlib
import functools
import json
import os
import re
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any

from getup_bench._io import atomic_write_json, holding, locked
from getup_bench.agents.base import Agent, AgentError, Policy, get_agent
from getup_bench.eval.evaluate import evaluate_policy
from getup_bench.results import add_seed, bank_hashes, current_git_commit, finalize, new_result, write_result
from getup_bench.tasks.registry import get_spec
from getup_bench.tasks.spec import TaskSpec

EVAL_EPISODES = 100  # per robot: the whole v0 evaluation bank
MAX_SEEDS = 1000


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
        if hi - lo >= MAX_SEEDS or len(seeds) >= MAX_SEEDS:
            raise RunError(f"bad --seeds {text!r}: at most {MAX_SEEDS} seeds in one run")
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


def _check_settings(root: Path, settings: dict, extend: bool = False, defaults: dict | None = None) -> None:
    """Refuse to mix seeds trained with other settings into one result.

    A hyperparameter that run.json lacks (a preset field added since) counts as its ``defaults``
    value, so runs recorded before it existed resume and extend. With ``extend``, a larger
    ``steps`` is the one change allowed: run.json is updated (seeds evaluated below the budget are
    trained on, see :func:`_reopen_seed`; one process per seed may extend the same run).
    """
    path = root / "run.json"
    if not path.exists():
        atomic_write_json(path, settings)
        return
    before = read_record(path, "remove it (it only holds the run's settings) if no seed has trained yet")
    # hyperparameters are compared as JSON (tuples become lists)
    now = json.loads(json.dumps(settings))
    if isinstance(before.get("hyperparameters"), dict) and defaults:
        before = {**before, "hyperparameters": {**defaults, **before["hyperparameters"]}}
    diff = sorted(k for k in set(before) | set(now) if before.get(k) != now.get(k))
    if diff and not _has_trained(root):  # an earlier attempt failed before any seed trained
        atomic_write_json(path, settings)
        return
    if extend:
        if others := [k for k in diff if k != "steps"]:
            raise RunError(f"--extend only raises --steps of the run in {root}; {', '.join(others)} differ")
        if now["steps"] < before["steps"]:
            raise RunError(f"--extend needs at least the --steps of the run in {root} ({before['steps']})")
        if diff:
            atomic_write_json(path, settings)
        return
    if diff:
        hint = ""
        if diff == ["steps"]:
            hint = (
                " or add --extend to train its seeds further"
                if now["steps"] > before["steps"]
                else f" (its seeds trained for {before['steps']} steps; --extend only raises that)"
            )
        shown = "; ".join(f"{k}: {_short(before.get(k))} -> {_short(now.get(k))}" for k in diff)
        raise RunError(
            f"{root} holds a run with other settings ({shown}); use another --out, remove that folder{hint}"
        )


def _short(value: Any, limit: int = 80) -> str:
    text = json.dumps(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


# Files that show a seed has trained (policies, records, SB3 and rsl-rl checkpoints).
_CHECKPOINT_GLOBS = ("checkpoint*", "model_*.pt")
# A seed whose training is under way (another process may be running it) or was killed.
_STARTED = "training.json"
_TRAINED_GLOBS = ("eval.json", "train.json", "policy.*", "at-*-steps", _STARTED, *_CHECKPOINT_GLOBS)


def _has_trained(root: Path) -> bool:
    return any(next(sd.glob(g), None) for sd in root.glob("seed-*") for g in _TRAINED_GLOBS)


def _attempt_commits(attempt: Path) -> list[str]:
    """The commits an interrupted attempt recorded (none from a damaged or older record)."""
    try:
        commits = json.loads(attempt.read_text()).get("git_commits", [])
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, AttributeError):
        return []
    return [c for c in commits if isinstance(c, str)] if isinstance(commits, list) else []


def _attempt_trained_s(attempt: Path, sd: Path) -> float | None:
    """Training time an interrupted seed had saved: its earlier attempts' time up to their last
    checkpoint (what came after it is trained again). None when an attempt's start is unknown."""
    try:
        record = json.loads(attempt.read_text())
        started, before = float(record["started"]), float(record.get("trained_s", 0.0))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, AttributeError, KeyError, TypeError, ValueError):
        return None
    saved = [f.stat().st_mtime for g in _CHECKPOINT_GLOBS for f in sd.glob(g)]
    return before + max(0.0, max(saved, default=started) - started)


def read_record(path: Path, fix: str) -> dict:
    """A JSON record of the run folder, or a RunError naming the file and ``fix``."""
    try:
        record = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise RunError(f"{path} is unreadable ({exc}); {fix}") from None
    if not isinstance(record, dict):
        raise RunError(f"{path} is not a JSON object; {fix}")
    return record


_EVAL_FIX = "delete it and run again: the seed's saved policy is evaluated again"


def read_eval(path: Path) -> dict:
    """A seed's eval.json (RunError naming the file when it is damaged)."""
    ev = read_record(path, _EVAL_FIX)
    missing = [k for k in ("seed", "env_steps", "per_robot") if k not in ev]
    if missing:
        raise RunError(f"{path} lacks {', '.join(missing)}; {_EVAL_FIX}")
    return ev


def trained_budget(record: dict) -> int:
    """The --steps a seed was trained for (records from before budgets were kept: its env steps)."""
    return int(record.get("steps_budget", record["env_steps"]))


def _reopen_seed(sd: Path, ev: dict, steps: int) -> int | None:
    """Move a seed's evaluation and final policy, trained for a budget below ``steps``, to
    ``sd/at-<n>-steps/`` (kept, not deleted) so that training resumes from its checkpoint.
    ``eval.json`` moves last: a kill in between leaves the seed finished, to be reopened again."""
    budget = trained_budget(ev)
    if budget >= steps:
        return None
    keep = sd / f"at-{budget}-steps"
    keep.mkdir(exist_ok=True)
    for f in ["train.json", *(p.name for p in sd.glob("policy.*")), "eval.json"]:
        if (sd / f).exists():
            os.replace(sd / f, keep / f)
    return budget


def train_seed(
    agent: Agent, cfg: RunConfig, spec: TaskSpec, preset: str, steps: int, backend: str, seed: int, sd: Path
) -> tuple[Policy, dict]:
    """The trained policy of one seed (reused when already saved) and its train.json record."""
    policy_file = sd / f"policy{agent.policy_class.suffix}"
    train_file = sd / "train.json"
    if policy_file.exists():  # trained earlier, killed before its evaluation finished
        try:
            policy = agent.policy_class.load(policy_file)
        except Exception as exc:  # noqa: BLE001 - any unreadable policy file gets the same advice
            raise RunError(
                f"{policy_file} cannot be loaded ({exc}); delete it to train seed {seed} again"
            ) from None
        _export_onnx(policy, sd)  # a kill right after saving the policy left no ONNX export
        if train_file.exists():
            return policy, read_record(
                train_file, f"delete it and {policy_file.name} to train the seed again"
            )
        record = {
            "env_steps": policy.env_steps if policy.env_steps is not None else steps,
            "steps_budget": steps,
            "train_wall_time_s": None,
        }
        atomic_write_json(train_file, record)
        return policy, record
    for stale in sd.glob(".*.tmp"):  # half-written files of a killed earlier attempt
        stale.unlink(missing_ok=True)
    # A seed that resumes after a kill counts each killed attempt's time up to its last checkpoint
    # (None if an attempt's start was not recorded). An extension adds the earlier training's.
    attempt = sd / _STARTED
    interrupted = attempt.exists()
    trained_s = _attempt_trained_s(attempt, sd) if interrupted else 0.0
    earlier = _earlier_training(sd, steps)
    # every commit that trained a part of this seed (a resume or an extension may be another's)
    before = [*(earlier or {}).get("git_commits", []), *(_attempt_commits(attempt) if interrupted else [])]
    commits = list(dict.fromkeys([*before, current_git_commit() or "unknown"]))
    marker = {"started": time.time(), "steps_budget": steps, "git_commits": commits}
    if trained_s is not None:
        marker["trained_s"] = trained_s
    atomic_write_json(attempt, marker)
    t0 = time.time()
    try:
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
    except BaseException:
        if not interrupted and not any(next(sd.glob(g), None) for g in _CHECKPOINT_GLOBS):
            attempt.unlink(missing_ok=True)  # failed before any progress: nothing to account for
        raise
    policy.save(policy_file)
    _export_onnx(policy, sd)
    wall: float | None = None if trained_s is None else time.time() - t0 + trained_s
    if earlier is not None and wall is not None:
        wall = None if earlier.get("train_wall_time_s") is None else wall + earlier["train_wall_time_s"]
    record = {
        "env_steps": policy.env_steps if policy.env_steps is not None else steps,
        "steps_budget": steps,
        "train_wall_time_s": wall,
        "git_commits": commits,
    }
    if policy.selection is not None:
        record["selection"] = policy.selection
    atomic_write_json(train_file, record)
    attempt.unlink(missing_ok=True)
    return policy, record


def _earlier_training(sd: Path, steps: int) -> dict | None:
    """train.json of the largest earlier budget this seed was extended from (``at-<n>-steps/``)."""
    budgets = [int(d.name[3:-6]) for d in sd.glob("at-*-steps") if d.name[3:-6].isdigit()]
    below = [n for n in budgets if n < steps and (sd / f"at-{n}-steps" / "train.json").exists()]
    if not below:
        return None
    return read_record(sd / f"at-{max(below)}-steps" / "train.json", "it is an earlier training's record")


def _export_onnx(policy: Policy, sd: Path) -> None:
    if not (sd / "policy.onnx").exists():
        with contextlib.suppress(AgentError):  # e.g. the random baseline has no ONNX form
            policy.export_onnx(sd / "policy.onnx")


def evaluate_seed(policy: Policy, spec: TaskSpec, seed: int, train: dict, episodes: int | None) -> dict:
    t0 = time.time()
    per_robot = evaluate_policy(policy, spec, episodes=episodes)
    eval_wall = time.time() - t0
    train_wall = train["train_wall_time_s"]  # None when the training record was lost
    return {
        "seed": seed,
        "env_steps": int(train["env_steps"]),
        "steps_budget": trained_budget(train),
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
            # the ONNX export first: it is what the leaderboards store and verify
            found = sorted((root / f"seed-{ev['seed']}").glob("policy.*"), key=lambda p: (p.suffix != ".onnx", p.name))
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
    current = functools.cache(lambda: bank_hashes(spec))  # built only where a record lacks it
    banks: dict[str, str] = {}
    for robot in spec.eval_robots:
        seen: dict[str, list] = {}
        for ev in evals:
            if (row := ev["per_robot"].get(robot)) is not None:
                seen.setdefault(row.get("bank_hash") or current()[robot], []).append(ev["seed"])
        if len(seen) > 1:
            where = "; ".join(f"bank {h}: seeds {', '.join(map(str, sd))}" for h, sd in seen.items())
            folder = root if root is not None else "the run folder"
            raise RunError(
                f"{robot}: the seeds were evaluated on different banks ({where}; the current bank "
                f"is {current()[robot]}). Delete seed-<k>/eval.json in {folder} for the seeds on another "
                "bank: the next run evaluates their saved policies again on the current bank"
            )
        banks[robot] = next(iter(seen)) if seen else current()[robot]
    return banks


@contextlib.contextmanager
def _seed_lock(sd: Path, seed: int):
    """Hold ``sd/.lock`` while a seed trains and evaluates: a second process on the same seed
    (the side-by-side workflow with overlapping --seeds) is refused instead of training it twice."""
    with holding(sd / ".lock", wait=False) as held:
        if not held:
            raise RunError(
                f"seed {seed} in {sd.parent} is being trained by another process (it holds "
                f"{sd / '.lock'}); give each process its own --seeds, or wait for it to finish"
            )
        yield


def _finished_seeds(root: Path) -> dict[int, dict]:
    """``{seed: eval.json record}`` of every evaluated seed in the run folder."""
    found = {}
    for path in root.glob("seed-*/eval.json"):
        name = path.parent.name.removeprefix("seed-")
        if name.isdigit():
            try:
                found[int(name)] = read_eval(path)
            except RunError:
                if path.exists():
                    raise
                # moved away since the glob (another process's --extend reopened it)
    return found


def _seed_list(seeds: Sequence[int]) -> str:
    return ",".join(map(str, seeds))


def _other_seeds(root: Path, seeds: Sequence[int], steps: int) -> tuple[list[dict], list[int]]:
    """Finished seeds of ``root`` not in ``seeds``: those trained for ``steps``, and the others' ids."""
    others = {k: ev for k, ev in _finished_seeds(root).items() if k not in seeds}
    same = sorted(k for k, ev in others.items() if trained_budget(ev) == steps)
    return [others[k] for k in same], sorted(set(others) - set(same))


def _by_seed(evals: list[dict]) -> list[dict]:
    return sorted(evals, key=lambda ev: ev["seed"])


def _check_budgets(root: Path, finished: dict[int, dict], seeds: Sequence[int], steps: int, extend: bool):
    """Without --extend, a finished seed of this command must have trained for ``steps``."""
    if extend:
        return
    short = sorted(k for k in seeds if k in finished and trained_budget(finished[k]) != steps)
    if short:
        budgets = ", ".join(f"seed {k}: {trained_budget(finished[k])}" for k in short)
        raise RunError(
            f"seeds {_seed_list(short)} in {root} trained for another budget than --steps {steps} "
            f"({budgets}); add --extend to train them on to {steps} steps"
        )


def _check_finished_banks(
    spec: TaskSpec, root: Path, seeds: Sequence[int], finished: dict[int, dict]
) -> None:
    """Refuse before training when finished seeds used another bank than new seeds would."""
    if finished and any(k not in finished for k in seeds):
        rows = {r: {"bank_hash": h} for r, h in bank_hashes(spec).items()}
        done = [finished[k] for k in sorted(finished)]
        evaluated_banks(spec, [*done, {"seed": "<new seeds>", "per_robot": rows}], root)


def run(cfg: RunConfig, log=print) -> dict:
    """Train and evaluate every seed of ``cfg`` (skipping finished ones); returns the result."""
    agent = get_agent(cfg.agent)
    preset = cfg.preset or agent.default_preset
    agent.preset(preset)  # unknown preset -> AgentError
    agent.set_overrides(cfg.overrides, preset)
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
    try:
        root.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise RunError(f"cannot create the run folder {root} ({exc}); choose another --out") from None
    _check_settings(root, settings, cfg.extend, agent.hyperparameter_defaults(preset))
    finished = _finished_seeds(root)
    _check_budgets(root, finished, cfg.seeds, steps, cfg.extend)
    if not cfg.extend:
        _check_finished_banks(spec, root, cfg.seeds, finished)
    started = time.time()
    evals: list[dict] = []
    first_policy: Policy | None = None
    for seed in cfg.seeds:
        sd = root / f"seed-{seed}"
        eval_file = sd / "eval.json"
        if seed in finished and trained_budget(finished[seed]) >= steps:
            log(f"seed {seed}: finished earlier ({eval_file}), skipping")
            evals.append(finished[seed])
            continue
        with _seed_lock(sd, seed):
            # Re-read under the lock: another process may have finished or extended it meanwhile.
            if eval_file.exists():
                current = read_eval(eval_file)
                budget = trained_budget(current)
                if budget == steps:
                    log(f"seed {seed}: finished meanwhile ({eval_file}), skipping")
                    evals.append(current)
                    continue
                if not (cfg.extend and budget < steps):
                    raise RunError(
                        f"seed {seed} in {root} was trained for {budget} steps by another process "
                        f"meanwhile, not {steps}; rerun with --steps {budget}"
                        + (" or --extend" if budget < steps else "")
                    )
                _reopen_seed(sd, current, steps)
                log(f"seed {seed}: extending from {budget} to {steps} steps (earlier evaluation kept)")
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
        # A kill or a compare mid-run never sees fewer seeds than before (see _write_run_result).
        _write_run_result(cfg, agent, spec, settings, evals, root, started)
    result, same, short = _write_run_result(cfg, agent, spec, settings, evals, root, started)
    if same:
        log(f"seeds {_seed_list(same)}: finished earlier (not in --seeds), included in the result")
    if short:
        log(
            f"seeds {_seed_list(short)}: trained for fewer than {steps} steps, not in the result "
            f"(--seeds {_seed_list(short)} --extend trains them on)"
        )
    if cfg.video is not None:
        from getup_bench.agents.video import record_video

        policy = first_policy
        if policy is None:
            policy_file = root / f"seed-{cfg.seeds[0]}" / f"policy{agent.policy_class.suffix}"
            policy = agent.policy_class.load(policy_file)
        log(f"video: {record_video(policy, spec, cfg.video)}")
    return result


def _write_run_result(cfg, agent, spec, settings, evals, root, started) -> tuple[dict, list[int], list[int]]:
    """Write ``root/result.json`` with ``evals`` and every other seed of the folder finished with
    the same budget (a process beside this one, or this command's seeds not reached yet), re-read
    under the folder's lock: processes sharing the folder write in turn, so the last write holds
    every seed. Returns the result, the other seeds included, and those of another budget left out."""
    with locked(root):
        kept, short = _other_seeds(root, [e["seed"] for e in evals], settings["steps"])
        result = _result(cfg, agent, spec, settings, _by_seed(evals + kept), root, started)
        write_result(root / "result.json", result)
    return result, [ev["seed"] for ev in kept], short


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
    picture: Path | None = None,
    out: Path | None = None,
    log=print,
    assets: str | None = None,
) -> dict:
    """Evaluate an exported ONNX policy on ``task`` (on asset set ``assets``, e.g. ``"uhg"``);
    returns a validated one-seed result.

    With ``out``, the result is written there before any ``video`` or ``picture`` is rendered (a
    failed render loses no evaluation).
    """
    import hashlib

    from getup_bench.agents.baselines import OnnxPolicy

    spec = get_spec(task, assets=assets)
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
    if out is not None:
        write_result(out, result)
    if video is not None:
        from getup_bench.agents.video import record_video

        log(f"video: {record_video(policy, spec, video)}")
    if picture is not None:
        from getup_bench.agents.video import record_strip

        log(f"picture: {record_strip(policy, spec, picture)}")
    return result
