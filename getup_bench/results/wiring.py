"""The three calls results, submit and verify make into the rest of getup-bench.

Kept in one module so tests can monkeypatch them (``wiring.bank_hash = ...``) and so there is
exactly one place to rewire if those APIs move. Callers must use ``wiring.<name>(...)``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from getup_bench.tasks.spec import TaskSpec

PolicyFn = Callable[[np.ndarray], np.ndarray]


def get_task_spec(task_id: str, assets: str | None = None) -> TaskSpec:
    """The installed :class:`TaskSpec` of ``task_id`` (raises ``KeyError`` for unknown ids)."""
    from getup_bench.tasks import get_spec

    return get_spec(task_id, assets=assets)


def bank_hash(spec: TaskSpec, robot: str) -> str:
    """Hash of the evaluation bank of ``robot`` under ``spec`` (``getup_bench.tasks.banks``)."""
    from getup_bench.tasks.banks import bank_hash as _bank_hash

    return str(_bank_hash(spec, robot))


def evaluate_policy(
    policy_fn: PolicyFn, spec: TaskSpec, robots: list[str] | None = None, episodes: int | None = None
) -> dict[str, dict[str, Any]]:
    """Evaluate ``policy_fn`` on the fixed evaluation banks: ``{robot: {success_rate, ...}}``."""
    from getup_bench.eval.evaluate import evaluate_policy as _evaluate

    return _evaluate(policy_fn, spec, robots=robots, episodes=episodes)
