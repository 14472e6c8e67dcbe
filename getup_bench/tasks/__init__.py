"""Standardized get-up tasks: specs, registry and Gymnasium registration."""

from getup_bench.tasks.registry import (
    ROBOT_TOKENS,
    ROBOTS,
    TASKS,
    UnknownTaskError,
    get_spec,
    task_ids,
)
from getup_bench.tasks.spec import BankSpec, DomainRandomization, ProceduralSpec, TaskSpec

__all__ = [
    "ROBOTS",
    "ROBOT_TOKENS",
    "TASKS",
    "BankSpec",
    "DomainRandomization",
    "ProceduralSpec",
    "TaskSpec",
    "UnknownTaskError",
    "get_spec",
    "task_ids",
]
