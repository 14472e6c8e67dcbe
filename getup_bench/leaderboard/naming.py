"""Robot keys, display tokens and the task ids the leaderboards and plots refer to."""

from __future__ import annotations

import re

try:
    from getup_bench.tasks.registry import ROBOT_TOKENS, ROBOTS, SCALING_SETS
except ImportError:  # the registry is optional for reading leaderboards
    SCALING_SETS = {}  # then no specialist stands in for a scaling point
    ROBOTS = ("bez1", "op3_rot", "bez2", "bez3", "sigmaban", "wolfgang", "nugus")
    ROBOT_TOKENS = {
        "bez1": "Bez1", "op3_rot": "OP3Rot", "bez2": "Bez2", "bez3": "Bez3",
        "sigmaban": "Sigmaban", "wolfgang": "Wolfgang", "nugus": "Nugus",
    }  # fmt: skip

SCALING_TARGETS = ("wolfgang", "sigmaban")
SCALING_KEYS = ("k1", "k2", "k3", "k4", "k5", "k6")
SHARED_TASK = "GetUp-LOO-Wolfgang"  # the paper's "best shared policy" (trained without Wolfgang)
ALL_TASK = "GetUp-All"  # the shared policy trained on all seven robots
_VERSION = re.compile(r"-v[0-9]+$")


def token(robot: str) -> str:
    return ROBOT_TOKENS.get(robot, robot)


def robot_from_token(tok: str) -> str | None:
    return {v: k for k, v in ROBOT_TOKENS.items()}.get(tok)


def base_id(task_id: str) -> str:
    """The task id without its version suffix (``GetUp-LOO-Wolfgang-v1`` -> ``GetUp-LOO-Wolfgang``)."""
    return _VERSION.sub("", task_id)


def version_of(task_id: str) -> str | None:
    m = _VERSION.search(task_id)
    return m.group(0)[1:] if m else None


def _versioned(base: str, version: str | None) -> str:
    return base if version is None else f"{base}-{version}"


def specialist_task(robot: str, version: str | None = None) -> str:
    """``GetUp-<Robot>-<version>`` (no version: the base id the plots key on)."""
    return _versioned(f"GetUp-{token(robot)}", version)


def loo_task(robot: str, version: str | None = None) -> str:
    return _versioned(f"GetUp-LOO-{token(robot)}", version)


def scale_task(target: str, key: str, version: str | None = None) -> str:
    return _versioned(f"GetUp-Scale-{token(target)}-{key}", version)


def scale_specialist(target: str, key: str) -> str | None:
    """The robot whose specialist trains as ``target``'s scaling point ``key`` does (a point of
    one training robot, k = 1), else None."""
    robots = SCALING_SETS.get(target, {}).get(key, ())
    return robots[0] if len(robots) == 1 else None
