"""getup-bench: the benchmark for humanoid fall recovery (get-up) across robot morphologies.

Importing the package registers every standardized task with Gymnasium; nothing is built or
generated at import. ``gymnasium.make("getup_bench:GetUp-Wolfgang-v1")`` works without a prior
import, and ``gymnasium.make_vec(id, num_envs=N)`` returns the batched
:class:`~getup_bench.tasks.envs.GetUpVectorEnv`.
"""

from __future__ import annotations

import warnings
from importlib.metadata import PackageNotFoundError
from importlib.metadata import version as _version

import gymnasium

from getup_bench.tasks.registry import EPISODE_STEPS, TASKS, UnknownTaskError, get_spec, task_ids
from getup_bench.tasks.spec import TaskSpec

try:
    __version__ = _version("getup-bench")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"

ENTRY_POINT = "getup_bench.tasks.envs:GetUpEnv"
VECTOR_ENTRY_POINT = "getup_bench.tasks.envs:GetUpVectorEnv"
MAX_EPISODE_STEPS = 100  # semantics v0: 5 s at 20 Hz (v1, v2: 101, as the released code)

# v1 and v2 are sibling tasks (the paper's reward and a fair one), not successive versions:
# Gymnasium's "out of date, upgrade to v2" note would misdirect; v0's own warning names v1.
warnings.filterwarnings("ignore", message=r".*The environment GetUp-\S+ is out of date", category=DeprecationWarning)


def register(task: TaskSpec, gym_id: str | None = None, *, force: bool = False) -> str:
    """Register ``task`` (a standardized or user :class:`TaskSpec`) with Gymnasium; returns its id.

    A standardized spec is registered by id (``kwargs={"task_id": id}``); any other spec is
    carried in the kwargs, so ``gymnasium.make(gym_id)`` builds exactly that task.
    """
    gym_id = gym_id or task.id
    if gym_id in gymnasium.registry:
        if not force:
            raise ValueError(f"{gym_id!r} is already registered with Gymnasium (pass force=True to replace)")
        del gymnasium.registry[gym_id]
    standard = TASKS.get(task.id) == task and gym_id == task.id
    gymnasium.register(
        id=gym_id,
        entry_point=ENTRY_POINT,
        vector_entry_point=VECTOR_ENTRY_POINT,
        kwargs={"task_id": task.id if standard else task},
        max_episode_steps=EPISODE_STEPS[task.semantics],
    )
    return gym_id


def _register_all() -> None:
    for task_id, spec in TASKS.items():
        if task_id not in gymnasium.registry:
            register(spec)


_register_all()

__all__ = [
    "MAX_EPISODE_STEPS",
    "TASKS",
    "TaskSpec",
    "UnknownTaskError",
    "__version__",
    "get_spec",
    "task_ids",
    "register",
]
