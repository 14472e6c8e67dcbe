"""What a sweep runs: run keys, the paper protocols and user sweep files (TOML)."""

from __future__ import annotations

import re
import tomllib
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

# Protocol name -> task families of the registry (paper-all is their union, in this order).
PROTOCOLS: dict[str, tuple[str, ...]] = {
    "paper-specialists": ("specialist",),
    "paper-loo": ("loo",),
    "paper-scaling": ("scale",),
    "paper-all": ("specialist", "loo", "scale"),
}
PAPER_SEEDS = tuple(range(10))
DEFAULT_PRESET = "default"
AGENT_DEFAULT = ""  # a sweep file that names no preset: each agent's default preset
_AGENT_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.+]*$")  # no "-": it joins agent and preset in paths
_PRESET_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.+-]*$")


class SweepConfigError(ValueError):
    """A sweep definition that is malformed (names the file, key and what would be right)."""


@dataclass(frozen=True, order=True)
class RunKey:
    """The identity of one run: one seed of one agent+preset on one task."""

    task: str
    agent: str
    preset: str
    seed: int

    @property
    def label(self) -> str:
        return f"{self.task}/{self.agent}-{self.preset}/seed-{self.seed}"

    @property
    def group(self) -> tuple[str, str, str]:
        """(task, agent, preset): the seeds of one group merge into one result."""
        return (self.task, self.agent, self.preset)

    def group_dir(self, out_dir: str | Path) -> Path:
        return Path(out_dir) / self.task / f"{self.agent}-{self.preset}"

    def seed_dir(self, out_dir: str | Path) -> Path:
        return self.group_dir(out_dir) / f"seed-{self.seed}"

    def eval_path(self, out_dir: str | Path) -> Path:
        """Where ``getup-bench run`` leaves this seed's evaluation once it finished."""
        return self.seed_dir(out_dir) / "eval.json"


@dataclass(frozen=True)
class Run:
    """A run key plus how to run it (training budget, hyperparameter changes, extra arguments).

    With ``sets`` (``KEY=VALUE`` pairs for ``getup-bench run --set``) the key's preset is the label
    the run folder gets (``cpu-rise+1a2b3c4d``) and ``base_preset`` the preset they change.
    """

    key: RunKey
    steps: int | None = None
    run_args: tuple[str, ...] = ()
    base_preset: str | None = None
    sets: tuple[str, ...] = ()

    def cli_args(self, out_dir: str | Path) -> list[str]:
        """The arguments of ``getup-bench`` that perform this run."""
        k = self.key
        preset = self.base_preset or k.preset
        args = ["run", "--agent", k.agent, "--preset", preset, "--task", k.task, "--seeds", str(k.seed)]
        if self.steps is not None:
            args += ["--steps", str(self.steps)]
        for pair in self.sets:
            args += ["--set", pair]
        return args + ["--out", str(out_dir), *self.run_args]


@dataclass
class SweepConfig:
    """A named list of runs (each key once)."""

    name: str
    runs: list[Run] = field(default_factory=list)

    def __post_init__(self) -> None:
        seen: dict[RunKey, Run] = {}
        for r in self.runs:
            if r.key in seen and seen[r.key] != r:
                raise SweepConfigError(
                    f"{r.key.label} is defined twice with different settings "
                    f"(steps {seen[r.key].steps} vs {r.steps}, run_args {list(seen[r.key].run_args)} "
                    f"vs {list(r.run_args)}, set {list(seen[r.key].sets)} vs {list(r.sets)})"
                )
            seen[r.key] = r
        self.runs = list(seen.values())


def parse_seeds(value: Any, where: str = "seeds") -> tuple[int, ...]:
    """Seeds from ``"0-9"``, ``"0,3,5-7"``, an int or a list of ints (sorted, unique)."""
    if isinstance(value, bool):
        raise SweepConfigError(f"{where}: expected seeds like 0-9, 0,2,5 or [0, 1], got {value!r}")
    if isinstance(value, int):
        items: list[int] = [value]
    elif isinstance(value, list | tuple):
        if not all(isinstance(v, int) and not isinstance(v, bool) for v in value):
            raise SweepConfigError(f"{where}: a seed list holds integers only, got {value!r}")
        items = list(value)
    elif isinstance(value, str):
        from getup_bench.agents.run import RunError
        from getup_bench.agents.run import parse_seeds as parse_seed_text

        try:
            items = list(parse_seed_text(value.replace(" ", "")))
        except RunError as exc:
            raise SweepConfigError(f"{where}: {exc}") from None
    else:
        raise SweepConfigError(f"{where}: expected seeds like 0-9, 0,2,5 or [0, 1], got {value!r}")
    if not items:
        raise SweepConfigError(f"{where}: no seeds given")
    if any(s < 0 for s in items):
        raise SweepConfigError(f"{where}: seeds are non-negative, got {value!r}")
    return tuple(sorted(set(items)))


DEFAULT_TASK_VERSION = "v1"  # protocols and family:NAME expand to the paper's task unless told


def check_task_version(version: Any, where: str = "task_version") -> str:
    from getup_bench.tasks.registry import VERSIONS

    if version not in VERSIONS:
        raise SweepConfigError(f"{where}: a task version, one of {', '.join(VERSIONS)}; got {version!r}")
    return version


def protocol_tasks(name: str, version: str = DEFAULT_TASK_VERSION) -> list[str]:
    """The task ids of a paper protocol at task ``version``, from the registry."""
    if name not in PROTOCOLS:
        raise SweepConfigError(
            f"unknown protocol {name!r}; known: {', '.join(PROTOCOLS)} or a sweep .toml file"
        )
    from getup_bench.tasks import task_ids

    check_task_version(version)
    return [t for fam in PROTOCOLS[name] for t in task_ids(fam, version)]


def check_task(task: str, where: str = "task") -> str:
    """``task`` if the registry knows it, else a :class:`SweepConfigError` with close matches."""
    from getup_bench.tasks import UnknownTaskError, get_spec

    if not isinstance(task, str):
        raise SweepConfigError(f"{where}: a task id is a string, got {task!r}")
    try:
        get_spec(task)
    except UnknownTaskError as exc:
        raise SweepConfigError(f"{where}: {exc}") from None
    return task


def check_name(value: Any, what: str, where: str) -> str:
    """An agent name (letters, digits, '_', '.', '+') or a preset name (these and '-')."""
    pattern, allowed = (
        (_AGENT_NAME, "'_', '.' or '+' (no '-')")
        if what == "agent"
        else (_PRESET_NAME, "'_', '.', '+' or '-'")
    )
    if not isinstance(value, str) or not pattern.match(value):
        raise SweepConfigError(f"{where}: {what} must be a name of letters, digits, {allowed}, got {value!r}")
    return value


def _check_steps(value: Any, where: str) -> int | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int) or value <= 0:
        raise SweepConfigError(f"{where}: steps is a positive integer, got {value!r}")
    return value


def _check_args(value: Any, where: str) -> tuple[str, ...]:
    if value is None:
        return ()
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise SweepConfigError(f'{where}: run_args is a list of strings, e.g. ["--eval-episodes", "10"]')
    if any(v == "--set" or v.startswith("--set=") for v in value):
        raise SweepConfigError(
            f"{where}: hyperparameter changes go in a set table, e.g. set = {{ gamma = 0.995 }}, not as "
            "--set in run_args (the sweep must know the run folder they give)"
        )
    return tuple(value)


def check_sets(value: Any, where: str) -> tuple[str, ...]:
    """A ``set`` table (``{ KEY = VALUE, ... }``) as ``getup-bench run --set`` pairs, by key
    (a tuple of ``KEY=VALUE`` strings, as the command line's ``--set`` gives them, passes as it is)."""
    if value is None:
        return ()
    if isinstance(value, tuple) and all(isinstance(v, str) for v in value):
        return tuple(sorted(value, key=lambda pair: pair.partition("=")[0].strip()))
    if not isinstance(value, dict) or not value:
        raise SweepConfigError(f"{where}: set is a table of hyperparameters, e.g. set = {{ gamma = 0.995 }}")
    pairs = []
    for key, v in sorted(value.items()):
        if isinstance(v, dict):
            raise SweepConfigError(f"{where}.{key}: a hyperparameter value is a number, string, bool or list")
        pairs.append(f"{key}={v!r}")
    return tuple(pairs)


def preset_label(agent: str, preset: str, sets: Sequence[str], where: str) -> str:
    """The preset label ``getup-bench run --preset PRESET --set ...`` gives its run folder (the
    changes checked as the run would check them)."""
    if not sets:
        return preset
    from getup_bench.agents import AgentError, get_agent

    try:
        a = get_agent(agent)
        a.preset(preset)
        a.set_overrides(sets, preset)
        chosen = a.preset(preset)
        if hasattr(chosen, "check"):
            chosen.check()
    except (AgentError, ValueError) as exc:
        raise SweepConfigError(f"{where}: {exc}") from None
    return a.preset_label(preset)


def grid(
    tasks: Iterable[str],
    agents: Iterable[str],
    presets: Iterable[str],
    seeds: Iterable[int],
    steps: int | None = None,
    run_args: Sequence[str] = (),
    sets: Sequence[str] = (),
    where: str = "sweep",
) -> list[Run]:
    """Every combination task × agent × preset × seed (``sets``: ``--set`` pairs for every run)."""
    sets = tuple(sets)
    named = {(a, p): _agent_default_preset(a) if p == AGENT_DEFAULT else p for a in agents for p in presets}
    labels = {ap: preset_label(ap[0], p, sets, where) for ap, p in named.items()}
    return [
        Run(RunKey(t, a, labels[a, p], int(s)), steps, tuple(run_args), named[a, p] if sets else None, sets)
        for t in tasks
        for a in agents
        for p in presets
        for s in seeds
    ]


def _agent_default_preset(agent: str) -> str:
    """The agent's own default preset (an unknown agent keeps "default"; the CLI names it)."""
    from getup_bench.agents import AgentError, get_agent

    try:
        return get_agent(agent).default_preset
    except AgentError:
        return DEFAULT_PRESET


def protocol_config(
    name: str,
    agent: str,
    preset: str = DEFAULT_PRESET,
    seeds: Iterable[int] = PAPER_SEEDS,
    steps: int | None = None,
    run_args: Sequence[str] = (),
    version: str = DEFAULT_TASK_VERSION,
    sets: Sequence[str] = (),
) -> SweepConfig:
    """A paper protocol for one agent+preset (changed by ``sets``, ``KEY=VALUE``), on task ``version``."""
    check_name(agent, "agent", "--agent")
    check_name(preset, "preset", "--preset")
    _check_args(list(run_args), "--run-args")
    tasks = protocol_tasks(name, version)
    runs = grid(tasks, [agent], [preset], seeds, steps, run_args, sets, "--set")
    return SweepConfig(f"{name}:{agent}-{runs[0].key.preset}", runs)


_TOP_KEYS = {
    "name", "agents", "agent", "presets", "preset", "seeds", "steps", "run_args", "set", "grid", "runs",
    "task_version",
}  # fmt: skip
_GRID_KEYS = {"tasks", "agents", "agent", "presets", "preset", "seeds", "steps", "run_args", "set"}
_RUN_KEYS = {"task", "agent", "preset", "seed", "seeds", "steps", "run_args", "set"}


def _unknown(table: Mapping[str, Any], allowed: set[str], where: str) -> None:
    extra = sorted(set(table) - allowed)
    if extra:
        raise SweepConfigError(
            f"{where}: unknown key(s) {', '.join(extra)}; allowed: {', '.join(sorted(allowed))}"
        )


def _names(table: Mapping[str, Any], plural: str, defaults: Mapping[str, Any], where: str) -> list[str]:
    """``agents = [...]`` / ``agent = "..."`` from the table, else from the file's top level/defaults."""
    singular = plural[:-1]
    for src, src_where in ((table, where), (defaults, "top level")):
        if plural in src and singular in src:
            raise SweepConfigError(f"{src_where}: give {plural} or {singular}, not both")
        if plural in src or singular in src:
            raw = src[plural] if plural in src else [src[singular]]
            if not isinstance(raw, list) or not raw:
                raise SweepConfigError(f"{src_where}: {plural} is a non-empty list of names")
            return [check_name(v, singular, f"{src_where}.{plural}") for v in raw]
    if plural == "presets":
        return [AGENT_DEFAULT]
    raise SweepConfigError(f"{where}: no {singular} given (set {plural} = [...] here or at the top level)")


def _tasks(raw: Any, where: str, version: str = DEFAULT_TASK_VERSION) -> list[str]:
    """Task ids; a protocol name (``paper-loo``) or ``family:NAME`` expands to its ``version`` tasks."""
    from getup_bench.tasks import task_ids

    if not isinstance(raw, list) or not raw:
        raise SweepConfigError(f'{where}.tasks: a non-empty list, e.g. ["GetUp-Bez1-v0", "paper-loo"]')
    out: list[str] = []
    for i, t in enumerate(raw):
        if isinstance(t, str) and t in PROTOCOLS:
            out += protocol_tasks(t, version)
        elif isinstance(t, str) and t.startswith("family:"):
            fam = t.split(":", 1)[1]
            ids = task_ids(fam, version)
            if not ids:
                raise SweepConfigError(f"{where}.tasks[{i}]: no task family {fam!r}")
            out += ids
        else:
            out.append(check_task(t, f"{where}.tasks[{i}]"))
    return list(dict.fromkeys(out))


def config_from_dict(
    data: Mapping[str, Any], source: str = "sweep", defaults: Mapping[str, Any] | None = None
) -> SweepConfig:
    """A :class:`SweepConfig` from a parsed sweep file; ``defaults`` fill keys the file leaves out.

    Layout: top-level defaults (``agents``, ``presets``, ``seeds``, ``steps``, ``run_args``, ``set``), then
    ``[[grid]]`` tables (``tasks`` × agents × presets × seeds) and/or ``[[runs]]`` tables.
    ``task_version`` (default v1) is the version protocols and ``family:NAME`` expand to.
    """
    _unknown(data, _TOP_KEYS, source)
    top = {k: v for k, v in (defaults or {}).items() if v is not None} | {
        k: v for k, v in data.items() if k not in ("grid", "runs", "name")
    }
    grids, runs_t = data.get("grid", []), data.get("runs", [])
    if isinstance(grids, dict):
        grids = [grids]
    if not isinstance(grids, list) or not isinstance(runs_t, list):
        raise SweepConfigError(f"{source}: use [[grid]] and [[runs]] tables (arrays of tables)")
    if not grids and not runs_t:
        raise SweepConfigError(f"{source}: defines no runs; add a [[grid]] (tasks = [...]) or [[runs]] table")
    version = check_task_version(top.get("task_version", DEFAULT_TASK_VERSION), f"{source}: task_version")
    runs: list[Run] = []
    for i, g in enumerate(grids):
        where = f"{source}: grid[{i}]"
        if not isinstance(g, dict):
            raise SweepConfigError(f"{where}: expected a table")
        _unknown(g, _GRID_KEYS, where)
        if "tasks" not in g:
            raise SweepConfigError(f"{where}: needs tasks = [...]")
        runs += grid(
            _tasks(g["tasks"], where, version),
            _names(g, "agents", top, where),
            _names(g, "presets", top, where),
            parse_seeds(g.get("seeds", top.get("seeds", list(PAPER_SEEDS))), f"{where}.seeds"),
            _check_steps(g.get("steps", top.get("steps")), f"{where}.steps"),
            _check_args(g.get("run_args", top.get("run_args")), f"{where}.run_args"),
            check_sets(g.get("set", top.get("set")), f"{where}.set"),
            where,
        )
    for i, r in enumerate(runs_t):
        where = f"{source}: runs[{i}]"
        if not isinstance(r, dict):
            raise SweepConfigError(f"{where}: expected a table")
        _unknown(r, _RUN_KEYS, where)
        if "task" not in r:
            raise SweepConfigError(f'{where}: needs task = "..."')
        if "seed" in r and "seeds" in r:
            raise SweepConfigError(f"{where}: give seed or seeds, not both")
        seeds = r.get("seed", r.get("seeds", top.get("seeds", list(PAPER_SEEDS))))
        runs += grid(
            [check_task(r["task"], f"{where}.task")],
            _names({"agent": r["agent"]} if "agent" in r else {}, "agents", top, where),
            _names({"preset": r["preset"]} if "preset" in r else {}, "presets", top, where),
            parse_seeds(seeds, f"{where}.seeds"),
            _check_steps(r.get("steps", top.get("steps")), f"{where}.steps"),
            _check_args(r.get("run_args", top.get("run_args")), f"{where}.run_args"),
            check_sets(r.get("set", top.get("set")), f"{where}.set"),
            where,
        )
    name = data.get("name", Path(source).stem)
    if not isinstance(name, str) or not name:
        raise SweepConfigError(f"{source}: name is a non-empty string")
    return SweepConfig(name, runs)


def load_config(path: str | Path, defaults: Mapping[str, Any] | None = None) -> SweepConfig:
    """Read a sweep file (TOML; ``.yaml``/``.yml`` if PyYAML is installed)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SweepConfigError(f"sweep file not found: {path}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise SweepConfigError(f"cannot read sweep file {path}: {exc}") from None
    if path.suffix in (".yaml", ".yml"):
        try:
            import yaml
        except ImportError:
            raise SweepConfigError(
                f"{path}: YAML sweep files need PyYAML (pip install pyyaml); or use TOML"
            ) from None
        try:
            data = yaml.safe_load(text)
        except yaml.YAMLError as exc:
            raise SweepConfigError(f"{path}: not valid YAML: {exc}") from None
        if not isinstance(data, dict):
            raise SweepConfigError(f"{path}: a sweep file is a mapping at the top level")
    else:
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise SweepConfigError(f"{path}: not valid TOML: {exc}") from None
    return config_from_dict(data, str(path), defaults)
