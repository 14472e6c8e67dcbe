"""The task registry: every standardized task id and its frozen :class:`TaskSpec`."""

from __future__ import annotations

import dataclasses
import difflib

from getup_bench.tasks.spec import ProceduralSpec, TaskSpec

ROBOTS: tuple[str, ...] = ("bez1", "op3_rot", "bez2", "bez3", "sigmaban", "wolfgang", "nugus")
ROBOT_TOKENS: dict[str, str] = {
    "bez1": "Bez1",
    "op3_rot": "OP3Rot",
    "bez2": "Bez2",
    "bez3": "Bez3",
    "sigmaban": "Sigmaban",
    "wolfgang": "Wolfgang",
    "nugus": "Nugus",
}
TOKEN_ROBOTS: dict[str, str] = {v: k for k, v in ROBOT_TOKENS.items()}

# Morphology-scaling training sets (the paper's Table 4: the robots of each scaling point).
SCALING_SETS: dict[str, dict[str, tuple[str, ...]]] = {
    "wolfgang": {
        "k1": ("op3_rot",),
        "k2": ("bez2", "sigmaban"),
        "k3": ("op3_rot", "bez2", "sigmaban"),
        "k4": ("bez1", "op3_rot", "bez2", "sigmaban"),
        "k5": ("bez1", "op3_rot", "bez2", "sigmaban", "nugus"),
        "k6": ("bez1", "op3_rot", "bez2", "bez3", "sigmaban", "nugus"),
        "Diverse3": ("bez1", "bez3", "nugus"),
    },
    "sigmaban": {
        "k1": ("bez3",),
        "k2": ("bez3", "op3_rot"),
        "k3": ("bez3", "op3_rot", "wolfgang"),
        "k4": ("bez2", "bez3", "op3_rot", "wolfgang"),
        "k5": ("bez2", "bez3", "op3_rot", "wolfgang", "nugus"),
        "k6": ("bez1", "op3_rot", "bez2", "bez3", "wolfgang", "nugus"),
        "Diverse3": ("bez1", "bez3", "nugus"),
    },
}


def _ordered(robots) -> tuple[str, ...]:
    return tuple(r for r in ROBOTS if r in set(robots))


VERSIONS: tuple[str, ...] = ("v0", "v1", "v2")
DEPRECATED: dict[str, str] = {"v0": "v1"}  # deprecated version -> its successor
# Control steps per episode: v1 and v2 keep the released code's 101 (its clock passes 5.0 s only
# after the 101st step); v0 cut them at 100.
EPISODE_STEPS: dict[str, int] = {"v0": 100, "v1": 101, "v2": 101}
# Built-in model revisions of each task version ({robot: revision}; robots not named: revision 1).
# Revision 2 of bez2 has the hip-yaw bracket that revision 1 lacks (getup_bench.robots.params).
VERSION_REVISIONS: dict[str, dict[str, int]] = {"v1": {"bez2": 2}, "v2": {"bez2": 2}}
VERSION_NOTES: dict[str, str] = {
    "v0": "deprecated: observation timing differs from the released code",
    "v1": "the paper's task, step for step the released environment",
    "v2": "v1 with a morphology-fair reward",
}


def _build_registry() -> dict[str, TaskSpec]:
    return {s.id: s for v in VERSIONS for s in _build_version(v)}


def _build_version(v: str) -> list[TaskSpec]:
    """Every task of version ``v`` (ids ``GetUp-...-v``); the v0 specs are unchanged (same hashes)."""
    specs: list[TaskSpec] = []
    for r in ROBOTS:
        t = ROBOT_TOKENS[r]
        specs.append(
            TaskSpec(
                id=f"GetUp-{t}-{v}",
                family="specialist",
                train_robots=(r,),
                eval_robots=(r,),
                description=f"Specialist: train and evaluate on {t}.",
            )
        )
    for r in ROBOTS:
        t = ROBOT_TOKENS[r]
        specs.append(
            TaskSpec(
                id=f"GetUp-LOO-{t}-{v}",
                family="loo",
                train_robots=tuple(x for x in ROBOTS if x != r),
                eval_robots=ROBOTS,
                zero_shot_robots=(r,),
                description=f"Leave-one-out: train on the six robots other than {t}; {t} is zero-shot.",
            )
        )
    specs.append(
        TaskSpec(
            id=f"GetUp-All-{v}",
            family="all",
            train_robots=ROBOTS,
            eval_robots=ROBOTS,
            description="Shared policy: train and evaluate on all seven robots.",
        )
    )
    for target, sets in SCALING_SETS.items():
        tt = ROBOT_TOKENS[target]
        for key, train in sets.items():
            train = _ordered(train)
            specs.append(
                TaskSpec(
                    id=f"GetUp-Scale-{tt}-{key}-{v}",
                    family="scale",
                    train_robots=train,
                    eval_robots=ROBOTS,
                    zero_shot_robots=tuple(x for x in ROBOTS if x not in train),
                    description=(
                        f"Morphology scaling towards {tt}: train on {len(train)} robot(s) "
                        f"({', '.join(ROBOT_TOKENS[x] for x in train)}); {tt} is zero-shot."
                    ),
                )
            )
    specs.append(
        TaskSpec(
            id=f"GetUp-Procedural-{v}",
            family="procedural",
            train_robots=(),
            eval_robots=ROBOTS,
            zero_shot_robots=ROBOTS,
            procedural=ProceduralSpec(num_morphologies=64, seed=0),
            description="Train on 64 sampled kid-size morphologies; evaluate zero-shot on all seven.",
        )
    )
    if v != "v0":  # v0 specs keep their fields (and so their hashes)
        specs = [dataclasses.replace(s, semantics=v, builtin_revisions=_revisions(s, v)) for s in specs]
    return specs


def _revisions(spec: TaskSpec, v: str) -> tuple[tuple[str, int], ...]:
    """The (robot, revision) pairs of VERSION_REVISIONS[v] among the robots of ``spec``."""
    robots = {*spec.train_robots, *spec.eval_robots}
    return tuple((r, n) for r, n in VERSION_REVISIONS.get(v, {}).items() if r in robots)


TASKS: dict[str, TaskSpec] = _build_registry()


class UnknownTaskError(KeyError):
    def __str__(self) -> str:  # KeyError quotes its message; keep it readable
        return str(self.args[0])


def task_ids(family: str | None = None, version: str | None = None) -> list[str]:
    """Registered ids, optionally of one ``family`` and/or task ``version`` ("v0", "v1", "v2")."""
    return [
        i for i, s in TASKS.items() if family in (None, s.family) and version in (None, s.semantics)
    ]


def get_spec(task_id: str, assets: str | None = None) -> TaskSpec:
    """The spec of ``task_id`` (optionally on another asset set, e.g. ``"uhg"``)."""
    bare = task_id.split(":", 1)[-1]
    spec = TASKS.get(bare)
    if spec is None:
        close = difflib.get_close_matches(bare, TASKS, n=3, cutoff=0.6)
        hint = f" Did you mean: {', '.join(close)}?" if close else ""
        raise UnknownTaskError(
            f"unknown task id {task_id!r}.{hint} `getup-bench tasks list` shows all {len(TASKS)} ids."
        )
    if assets and assets != spec.assets:
        spec = spec.with_assets(assets)
    return spec
