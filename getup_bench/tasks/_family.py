"""The shared builder of the PettingZoo-style task-family modules (``loo_v0`` etc.).

Each family module is ``family(name, version).export(globals())``: it gets ``TASK_IDS``, ``spec(...)``,
``env(...)`` (``gymnasium.make``) and ``vec_env(..., num_envs=16)`` (``gymnasium.make_vec``, our
batched env). The family's selector arguments (``robot``, ``target``/``k``) pick one task id.
"""

from __future__ import annotations

import difflib
import inspect
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import gymnasium

import getup_bench  # noqa: F401  (registers the ids with Gymnasium)
from getup_bench.tasks.registry import ROBOT_TOKENS, ROBOTS, SCALING_SETS, get_spec, task_ids
from getup_bench.tasks.spec import TaskSpec

_TOKEN_LOWER = {t.lower(): r for r, t in ROBOT_TOKENS.items()}


def robot_name(robot: str, allowed: tuple[str, ...] = ROBOTS, what: str = "robot") -> str:
    """Canonical robot name from ``"wolfgang"``, ``"Wolfgang"`` or ``"op3-rot"``; ValueError otherwise."""
    key = str(robot).strip().lower().replace("-", "_")
    name = key if key in ROBOTS else _TOKEN_LOWER.get(key.replace("_", ""))
    if name not in allowed:
        close = difflib.get_close_matches(key, allowed, n=2, cutoff=0.5)
        hint = f" Did you mean {' or '.join(close)}?" if close else ""
        raise ValueError(f"unknown {what} {robot!r}; choose one of {', '.join(allowed)}.{hint}")
    return name


def _scale_key(k: int | str) -> str:
    s = str(k).strip().lower()
    if s in ("diverse3", "diverse"):
        return "Diverse3"
    s = s.removeprefix("k")
    if isinstance(k, bool) or not s.isdigit() or not 1 <= int(s) <= 6:
        raise ValueError(f"k must be 1..6 or 'diverse3', got {k!r}")
    return f"k{int(s)}"


@dataclass(frozen=True)
class Family:
    """One task family of one version: how the selector arguments map to one id."""

    family: str
    select: Callable[..., str]  # selector kwargs -> task id without its version suffix
    version: str = "v0"

    @property
    def task_ids(self) -> list[str]:
        return task_ids(self.family, self.version)

    def task_id(self, *args: Any, **selector: Any) -> str:
        return f"{self.select(*args, **selector)}-{self.version}"

    def export(self, namespace: dict[str, Any]) -> None:
        """Define ``TASK_IDS``, ``spec``, ``env`` and ``vec_env`` in a family module's namespace."""
        sig = inspect.signature(self.select)
        params = list(sig.parameters.values())

        def spec(*args: Any, assets: str | None = None, **selector: Any) -> TaskSpec:
            return get_spec(self.task_id(*args, **selector), assets=assets)

        def env(*args: Any, **kwargs: Any) -> gymnasium.Env:
            task_id, kwargs = self._split(params, args, kwargs)
            return gymnasium.make(task_id, **kwargs)

        def vec_env(*args: Any, num_envs: int = 16, **kwargs: Any) -> gymnasium.vector.VectorEnv:
            task_id, kwargs = self._split(params, args, kwargs)
            return gymnasium.make_vec(task_id, num_envs=num_envs, **kwargs)

        sel = ", ".join(p.name for p in params)
        what = f"the {self.family} {self.version} task" + (f" selected by ({sel})" if sel else "")
        spec.__doc__ = f"The frozen TaskSpec of {what}; ``assets='uhg'`` for the official models."
        env.__doc__ = f"``gymnasium.make`` of {what}; other kwargs go to GetUpEnv (split, seed, ...)."
        vec_env.__doc__ = f"``gymnasium.make_vec`` of {what}: the batched GetUpVectorEnv."
        for fn, var in ((spec, False), (env, True), (vec_env, True)):
            fn.__signature__ = _signature(fn, params, var)
            fn.__module__ = namespace["__name__"]
        namespace.update(TASK_IDS=self.task_ids, spec=spec, env=env, vec_env=vec_env)

    def _split(
        self, params: list[inspect.Parameter], args: tuple, kwargs: dict[str, Any]
    ) -> tuple[str, dict[str, Any]]:
        """Separate the selector arguments from the env kwargs; returns (task id, env kwargs)."""
        names = [p.name for p in params]
        if len(args) > len(names):
            raise TypeError(f"expected at most {len(names)} positional argument(s) ({', '.join(names)})")
        selector = dict(zip(names, args, strict=False))
        for n in names[len(args) :]:
            if n in kwargs:
                selector[n] = kwargs.pop(n)
        return self.task_id(**selector), kwargs


def _signature(fn: Callable, params: list[inspect.Parameter], var: bool) -> inspect.Signature:
    """``fn``'s displayed signature: the selector parameters, its keyword-only ones, ``**kwargs``."""
    own = list(inspect.signature(fn).parameters.values())
    kw = [p for p in own if p.kind is p.KEYWORD_ONLY]
    rest = [p for p in own if p.kind is p.VAR_KEYWORD and var]
    return inspect.Signature([*params, *kw, *rest])


def _specialist(robot: str) -> str:
    return f"GetUp-{ROBOT_TOKENS[robot_name(robot)]}"


def _loo(robot: str) -> str:
    """``robot`` is the held-out (zero-shot) robot."""
    return f"GetUp-LOO-{ROBOT_TOKENS[robot_name(robot)]}"


def _all() -> str:
    return "GetUp-All"


def _scale(target: str, k: int | str) -> str:
    t = robot_name(target, tuple(SCALING_SETS), "scaling target")
    return f"GetUp-Scale-{ROBOT_TOKENS[t]}-{_scale_key(k)}"


def _procedural() -> str:
    return "GetUp-Procedural"


_SELECTORS: dict[str, Callable[..., str]] = {
    "specialist": _specialist,
    "loo": _loo,
    "all": _all,
    "scale": _scale,
    "procedural": _procedural,
}


def family(name: str, version: str) -> Family:
    """The family ``name`` ("specialist", "loo", "all", "scale", "procedural") of task ``version``."""
    return Family(name, _SELECTORS[name], version)


FAMILIES: dict[str, Family] = {name: family(name, "v0") for name in _SELECTORS}  # v0, as released
