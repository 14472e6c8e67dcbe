"""Run results: one schema'd JSON per run (task hash, bank hashes, agent, per-seed success rates).

Success rates are fractions in 0..1 everywhere; the paper's percent values are converted on import.
Typical use::

    res = new_result(spec, agent="crossq", preset="paper", hyperparameters=hp, backend="mujoco")
    add_seed(res, seed=0, per_robot=evaluate_policy(...), env_steps=600_000, wall_time_s=812.4)
    write_result("runs/x/result.json", finalize(res))
"""

from __future__ import annotations

import datetime as _dt
import functools
import json
import math
import os
import platform
import statistics
import subprocess
from collections.abc import Mapping
from importlib import metadata
from pathlib import Path
from typing import Any

from getup_bench._io import atomic_write_json
from getup_bench.eval.stats import summarize
from getup_bench.results import wiring
from getup_bench.tasks.spec import TaskSpec

SCHEMA_VERSION = 1
SCHEMA_PATH = Path(__file__).with_name("result.schema.json")
MAX_RESULT_BYTES = 5 * 1024 * 1024
_RATE_TOL = 1e-6


class ResultError(ValueError):
    """A result that is malformed, fails the schema, or is internally inconsistent. The message is
    one line (the first problem); ``problems`` lists every one."""

    def __init__(self, message: str, problems: list[str] | None = None):
        super().__init__(message)
        self.problems = problems or [message]


@functools.cache
def result_schema() -> dict:
    """The result JSON Schema (draft 2020-12)."""
    return json.loads(SCHEMA_PATH.read_text())


def _error_path(err) -> str:
    return "/".join(str(p) for p in err.absolute_path) or "(top level)"


def schema_errors(obj: Any, schema: dict | None = None) -> list[str]:
    """Every schema violation as ``"path: message"``, sorted by path."""
    import jsonschema

    validator = jsonschema.Draft202012Validator(schema or result_schema())
    errors = []
    for err in validator.iter_errors(obj):
        # Point at the most specific failing branch of oneOf/anyOf where there is one.
        leaf = (
            min(err.context, key=lambda e: len(e.absolute_schema_path), default=None) if err.context else None
        )
        msg = err.message if leaf is None else f"{err.message} ({leaf.message})"
        errors.append(f"{_error_path(err)}: {msg[:300]}")
    return sorted(set(errors))


def consistency_errors(obj: Mapping[str, Any]) -> list[str]:
    """Checks the schema cannot express: counts vs rates, robots vs the task, summary vs seeds."""
    errors: list[str] = []
    task = obj["task"]
    eval_robots = set(task["eval_robots"])
    if not set(task["zero_shot_robots"]) <= eval_robots:
        errors.append("task/zero_shot_robots: must be a subset of task/eval_robots")
    seen_seeds: set[int] = set()
    robots: set[str] = set()
    for i, s in enumerate(obj["seeds"]):
        if s["seed"] is not None:
            if s["seed"] in seen_seeds:
                errors.append(f"seeds/{i}/seed: seed {s['seed']} appears twice")
            seen_seeds.add(s["seed"])
        for robot, r in s["per_robot"].items():
            where = f"seeds/{i}/per_robot/{robot}"
            robots.add(robot)
            if robot not in eval_robots:
                errors.append(f"{where}: {robot!r} is not an evaluation robot of {task['id']}")
            if r["successes"] > r["episodes"]:
                errors.append(f"{where}: successes {r['successes']} > episodes {r['episodes']}")
            elif abs(r["success_rate"] - r["successes"] / r["episodes"]) > _RATE_TOL:
                errors.append(
                    f"{where}/success_rate: {r['success_rate']} != successes/episodes "
                    f"= {r['successes']}/{r['episodes']} (rates are fractions 0..1)"
                )
    for robot in sorted(robots - set(obj["summary"])):
        errors.append(f"summary: no row for {robot!r}, which seeds have results for")
    for robot, row in obj["summary"].items():
        if robot not in robots:
            errors.append(f"summary/{robot}: no seed has results for {robot!r}")
            continue
        rates = seed_rates(obj, robot)
        if row["n_seeds"] != len(rates):
            errors.append(f"summary/{robot}/n_seeds: {row['n_seeds']} but {len(rates)} seeds have {robot}")
        elif abs(row["mean"] - sum(rates) / len(rates)) > _RATE_TOL:
            errors.append(f"summary/{robot}/mean: {row['mean']} is not the mean of the per-seed rates")
        elif len(rates) > 1 and (row["sd"] is None or abs(row["sd"] - statistics.stdev(rates)) > _RATE_TOL):
            errors.append(f"summary/{robot}/sd: {row['sd']} is not the SD (ddof=1) of the per-seed rates")
        if row["zero_shot"] != (robot in task["zero_shot_robots"]):
            errors.append(f"summary/{robot}/zero_shot: disagrees with task/zero_shot_robots")
    return errors


def first_problem(what: str, errors: list[str]) -> str:
    """One line: ``what``, the first problem, and how many more there are."""
    more = f" (and {len(errors) - 1} more)" if len(errors) > 1 else ""
    return f"{what}: {errors[0]}{more}"


def validate_result(obj: Any) -> None:
    """Raise :class:`ResultError` listing every problem (schema first, then consistency)."""
    if isinstance(obj, Mapping) and "schema_version" in obj and obj["schema_version"] != SCHEMA_VERSION:
        raise ResultError(
            f"unsupported result schema_version {obj['schema_version']!r}: "
            f"this getup-bench reads version {SCHEMA_VERSION}"
        )
    errors = [f"{path}: {value} is not a finite number" for path, value in _nonfinite(obj)]
    errors += schema_errors(obj)
    if not errors:
        errors = consistency_errors(obj)
    if errors:
        raise ResultError(first_problem("invalid result", errors), errors)


def _nonfinite(obj: Any, path: str = "") -> list[tuple[str, float]]:
    """(path, value) of every NaN or infinite number (JSON Schema bounds do not reject them)."""
    if isinstance(obj, float):
        return [] if math.isfinite(obj) else [(path or "(top level)", obj)]
    if isinstance(obj, Mapping):
        return [hit for k, v in obj.items() for hit in _nonfinite(v, f"{path}/{k}" if path else str(k))]
    if isinstance(obj, list | tuple):
        return [hit for i, v in enumerate(obj) for hit in _nonfinite(v, f"{path}/{i}" if path else str(i))]
    return []


def seed_rates(obj: Mapping[str, Any], robot: str) -> list[float]:
    """Per-seed success rates of ``robot`` (seeds that evaluated it, in order)."""
    return [float(s["per_robot"][robot]["success_rate"]) for s in obj["seeds"] if robot in s["per_robot"]]


def result_robots(obj: Mapping[str, Any]) -> list[str]:
    """Robots with results, in the task's evaluation order."""
    have = {r for s in obj["seeds"] for r in s["per_robot"]}
    order = list(obj["task"]["eval_robots"])
    return [r for r in order if r in have] + sorted(have - set(order))


def summary_row(rates: list[float], zero_shot: bool, seed: int = 0) -> dict[str, Any]:
    """Summary of per-seed fractions. The statistics run in percent units (as the paper does), so
    bootstrap ties are exact and CIs reproduce paper-results.json; values are stored as fractions."""
    pct = [round(100.0 * r, 9) for r in rates]
    s = summarize(pct, seed=seed)

    def frac(v: float) -> float:
        return min(1.0, max(0.0, v / 100.0))

    row: dict[str, Any] = {
        "mean": frac(s.mean),
        "sd": None if s.sd is None else s.sd / 100.0,
        "sem": None if s.sem is None else s.sem / 100.0,
        "ci95": None if s.ci95 is None else [frac(s.ci95[0]), frac(s.ci95[1])],
        "n_seeds": s.n_seeds,
        "zero_shot": zero_shot,
    }
    if s.note:
        row["note"] = s.note
    return row


def summarize_result(obj: dict[str, Any], seed: int = 0) -> dict[str, Any]:
    """Fill ``obj["summary"]`` from ``obj["seeds"]`` (in place; also returned)."""
    zero_shot = set(obj["task"]["zero_shot_robots"])
    obj["summary"] = {r: summary_row(seed_rates(obj, r), r in zero_shot, seed) for r in result_robots(obj)}
    return obj


def task_block(spec: TaskSpec) -> dict[str, Any]:
    """The ``task`` block of a result for ``spec``."""
    return {
        "id": spec.id,
        "spec_hash": spec.hash,
        "family": spec.family,
        "semantics": spec.semantics,
        "assets": spec.assets,
        "train_robots": list(spec.train_robots),
        "eval_robots": list(spec.eval_robots),
        "zero_shot_robots": list(spec.zero_shot_robots),
    }


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo`` on Linux), else what ``platform`` knows."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown CPU"


def collect_versions() -> dict[str, str | None]:
    """Versions of getup-bench, Python and the libraries that change results (no imports)."""
    out: dict[str, str | None] = {"python": platform.python_version(), "platform": platform.platform()}
    out["cpu"] = f"{cpu_model()[:100]} ({os.cpu_count()} logical cores)"
    for key, dist in [
        ("getup_bench", "getup-bench"),
        ("mujoco", "mujoco"),
        ("mujoco_warp", "mujoco-warp"),
        ("warp", "warp-lang"),
        ("torch", "torch"),
        ("numpy", "numpy"),
        ("scipy", "scipy"),
        ("gymnasium", "gymnasium"),
        ("stable_baselines3", "stable-baselines3"),
        ("onnxruntime", "onnxruntime"),
    ]:
        try:
            out[key] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            if key in ("getup_bench", "mujoco", "torch"):
                out[key] = None
    return out


def current_git_commit() -> str | None:
    """HEAD of the git checkout getup-bench runs from (``-dirty`` when the package's files have
    uncommitted changes), or ``None`` (installed wheel, no git)."""
    here = Path(__file__).resolve().parent

    def git(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run(
            ["git", *args], cwd=here, capture_output=True, text=True, timeout=5, check=False
        )

    try:
        out = git("rev-parse", "HEAD")
        sha = out.stdout.strip()
        if out.returncode != 0 or len(sha) != 40:
            return None
        status = git("status", "--porcelain", "--untracked-files=no", "--", str(here.parent))
    except (OSError, subprocess.SubprocessError):
        return None
    return f"{sha}-dirty" if status.returncode == 0 and status.stdout.strip() else sha


def bank_hashes(spec: TaskSpec, robots: list[str] | None = None) -> dict[str, str]:
    """``{robot: bank_hash}`` for the evaluation robots of ``spec``."""
    return {r: wiring.bank_hash(spec, r) for r in (robots or spec.eval_robots)}


def now_iso() -> str:
    return _dt.datetime.now(_dt.UTC).replace(microsecond=0).isoformat().replace("+00:00", "Z")


_UNSET: Any = object()


def new_result(
    task: TaskSpec | str,
    *,
    agent: str,
    preset: str | None = None,
    hyperparameters: Mapping[str, Any] | None = None,
    backend: str | None = None,
    device: str | None = None,
    banks: Mapping[str, str] | None = None,
    git_commit: str | None = _UNSET,
    created: str | None = None,
    notes: list[str] | None = None,
    extra: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """A result with no seeds yet. ``banks=None`` computes the bank hashes of the eval robots."""
    spec = wiring.get_task_spec(task) if isinstance(task, str) else task
    obj: dict[str, Any] = {
        "schema_version": SCHEMA_VERSION,
        "task": task_block(spec),
        "banks": dict(banks) if banks is not None else bank_hashes(spec),
        "agent": {"name": agent, "preset": preset, "hyperparameters": _jsonable(dict(hyperparameters or {}))},
        "backend": backend,
        "device": device,
        "versions": collect_versions(),
        "git_commit": current_git_commit() if git_commit is _UNSET else git_commit,
        "created": created or now_iso(),
        "seeds": [],
        "summary": {},
    }
    if notes:
        obj["notes"] = list(notes)
    if extra:
        obj["extra"] = _jsonable(dict(extra))
    return obj


def seed_record(
    seed: int | None,
    per_robot: Mapping[str, Mapping[str, Any]],
    *,
    env_steps: int | None = None,
    wall_time_s: float | None = None,
    policy_path: str | os.PathLike | None = None,
) -> dict[str, Any]:
    """One seed's entry. ``per_robot`` is what ``evaluate_policy`` returns (numpy scalars are fine)."""
    rows: dict[str, Any] = {}
    for robot, r in per_robot.items():
        successes, episodes = int(r["successes"]), int(r["episodes"])
        rate = r.get("success_rate")
        tts = r.get("time_to_stand_mean_s")
        rows[str(robot)] = {
            "success_rate": float(rate) if rate is not None else successes / max(episodes, 1),
            "successes": successes,
            "episodes": episodes,
            "time_to_stand_mean_s": None if tts is None or not math.isfinite(float(tts)) else float(tts),
        }
    rec: dict[str, Any] = {
        "seed": None if seed is None else int(seed),
        "env_steps": None if env_steps is None else int(env_steps),
        "wall_time_s": None if wall_time_s is None else float(wall_time_s),
        "per_robot": rows,
    }
    if policy_path is not None:
        rec["policy_path"] = str(policy_path)
    return rec


def add_seed(
    result: dict[str, Any], seed: int | None, per_robot: Mapping[str, Mapping[str, Any]], **kw
) -> dict:
    """Append a :func:`seed_record` to ``result["seeds"]``; returns the record."""
    rec = seed_record(seed, per_robot, **kw)
    result["seeds"].append(rec)
    return rec


def finalize(result: dict[str, Any], seed: int = 0) -> dict[str, Any]:
    """Fill the summary and validate; returns ``result``."""
    summarize_result(result, seed=seed)
    validate_result(result)
    return result


MAX_JSON_DEPTH = 32


def _depth(obj: Any) -> int:
    """Nesting depth of a parsed JSON value (iterative, so hostile input cannot exhaust the stack)."""
    deepest, stack = 0, [(obj, 1)]
    while stack:
        value, d = stack.pop()
        if isinstance(value, dict | list):
            deepest = max(deepest, d)
            if d <= MAX_JSON_DEPTH:
                stack.extend((v, d + 1) for v in (value.values() if isinstance(value, dict) else value))
    return deepest


def loads_json(data: bytes, source: str, error: type[Exception] = ValueError) -> Any:
    """Parsed JSON of ``data``; ``error`` with one line naming ``source`` for non-UTF-8, invalid,
    truncated or too deeply nested input."""
    try:
        obj = json.loads(data.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise error(f"{source}: not UTF-8 text ({exc})") from None
    except json.JSONDecodeError as exc:
        at_end = exc.pos >= len(data.rstrip()) - 1 or exc.msg.startswith("Unterminated")
        hint = " (truncated file?)" if at_end else ""
        raise error(f"{source}: not valid JSON: {exc.msg} at line {exc.lineno} column {exc.colno}{hint}") from None
    except RecursionError:
        raise error(f"{source}: JSON nested too deeply (the limit is {MAX_JSON_DEPTH} levels)") from None
    if _depth(obj) > MAX_JSON_DEPTH:
        raise error(f"{source}: JSON nested too deeply (the limit is {MAX_JSON_DEPTH} levels)")
    return obj


def parse_result_bytes(data: bytes, source: str = "result") -> dict[str, Any]:
    """Parse and validate a result from bytes (clear errors for truncated or non-JSON input)."""
    obj = loads_json(data, source, ResultError)
    if not isinstance(obj, dict):
        raise ResultError(f"{source}: a result is a JSON object, got {type(obj).__name__}")
    validate_result(obj)
    return obj


def read_capped(path: str | os.PathLike, max_bytes: int, what: str = "file") -> bytes:
    """Read at most ``max_bytes`` from ``path``; larger files are refused before reading them whole."""
    path = Path(path)
    try:
        size = path.stat().st_size
    except FileNotFoundError:
        raise ResultError(f"{what} not found: {path}") from None
    if not path.is_file():
        raise ResultError(f"{what} is not a regular file: {path}")
    if size > max_bytes:
        raise ResultError(f"{what} {path} is {size} bytes; the limit is {max_bytes} bytes")
    with path.open("rb") as f:
        data = f.read(max_bytes + 1)
    if len(data) > max_bytes:
        raise ResultError(f"{what} {path} is larger than the limit of {max_bytes} bytes")
    return data


def load_result(path: str | os.PathLike, max_bytes: int = MAX_RESULT_BYTES) -> dict[str, Any]:
    """Read and validate a result JSON file."""
    return parse_result_bytes(read_capped(path, max_bytes, "result file"), source=str(path))


def write_result(path: str | os.PathLike, obj: dict[str, Any]) -> Path:
    """Validate and write atomically (temp file + rename)."""
    validate_result(obj)
    return atomic_write_json(path, obj)


def _jsonable(value: Any) -> Any:
    """Plain JSON types from numpy scalars/arrays, tuples and paths (for hyperparameters)."""
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if hasattr(value, "tolist"):
        return _jsonable(value.tolist())
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    if value is None or isinstance(value, bool | int | float | str):
        return value
    return str(value)
